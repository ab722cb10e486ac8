"""A node's freshness manager: its trips, its streams, and the syncs of the others.

Per node: one trip counter of its own (persisted before use, :mod:`.store`) shared by
all the streams it sends, each with its own message counter; per other node the last
trip accepted from it, the key its sync named, and the streams received from it. A
sync from a node starts a new trip on every stream received from it (and closes its
stream-authenticator window); a sync with the request flag also asks this node to start
a new trip (``SyncResult.request``: the caller sends :meth:`begin_trip`'s sync).

Resynchronisation cases: this node restarts or leaves bus-off -> :meth:`begin_trip`
with ``request=True``; another node restarts -> its sync arrives, then (request) this
node answers with a trip of its own; either way every stream continues from message
counter 0 of a trip no node has used before.
"""

from __future__ import annotations

from pathlib import Path

from can_protocol.secoc.freshness import TRIP_MAX
from can_protocol.secoc.keys import KeyRing
from can_protocol.secoc.mac import MacEngine
from can_protocol.secoc.pdu import RxStream, TxStream
from can_protocol.secoc.status import AuthStatus
from can_protocol.secoc.store import FreshnessState, load_state, save_state
from can_protocol.secoc.sync import SyncResult, build_sync, engines_of, verify_sync
from can_protocol.secoc.window import WindowReceiver, WindowSender

__all__ = ["FreshnessManager"]


def _start(stream: TxStream | RxStream | WindowSender | WindowReceiver, trip: int) -> None:
    if isinstance(stream, TxStream | RxStream):
        stream.freshness.start_trip(trip)
    else:
        stream.start_trip(trip)


class FreshnessManager:
    """Freshness and keys of one node (``own_node``) on the authenticated bus."""

    def __init__(self, own_node: int, keys: KeyRing, state_path: str | Path,
                 create: bool = False) -> None:
        self.own_node = own_node
        self.state_path = Path(state_path)
        self.state: FreshnessState = load_state(self.state_path, create=create)
        self.engines = engines_of(keys)
        self.tx_engine: MacEngine = self.engines[keys.current.key_id]
        self._tx: list[TxStream | WindowSender] = []
        self._rx: dict[int, list[RxStream | WindowReceiver]] = {}
        #: per other node the MAC engine of the key its current trip uses (set by its
        #: accepted sync; read per frame by the receive path)
        self.rx_engines: dict[int, MacEngine] = {}
        #: the trip begun by this process (0: none yet; the persisted one is never reused)
        self.current_trip = 0

    def begin_trip(self, request: bool = False) -> bytes:
        """Start a new trip of this node (persisted first) and return its sync payload;
        every stream this node sends continues from message counter 0."""
        trip = self.state.own_trip + 1
        if trip > TRIP_MAX:
            raise RuntimeError("the trip counter is exhausted: install a new key")
        self.state.own_trip = trip
        save_state(self.state_path, self.state)
        self.current_trip = trip
        for stream in self._tx:
            _start(stream, trip)
        return build_sync(self.tx_engine, self.own_node, trip, request)

    def on_sync(self, node: int, data: bytes) -> SyncResult:
        """Check node ``node``'s sync; when OK, persist its trip and restart every
        stream received from it on that trip."""
        result = verify_sync(self.engines, node, data, self.state.accepted.get(node, 0))
        if result.status is not AuthStatus.OK:
            return result
        self.state.accepted[node] = result.trip
        save_state(self.state_path, self.state)
        engine = self.engines.get(result.key_id)
        if engine is None:
            self.rx_engines.pop(node, None)
        else:
            self.rx_engines[node] = engine
        for stream in self._rx.get(node, ()):
            _start(stream, result.trip)
        return result

    def engine_for(self, node: int) -> MacEngine | None:
        """The MAC engine of the key node ``node``'s current trip uses (None before its
        first accepted sync)."""
        return self.rx_engines.get(node)

    def add_tx(self, stream: TxStream | WindowSender) -> TxStream | WindowSender:
        """Register a stream this node sends (it follows this node's trips; before the
        first :meth:`begin_trip` of the process it is in trip 0, which no receiver takes)."""
        self._tx.append(stream)
        if self.current_trip:
            _start(stream, self.current_trip)
        return stream

    def add_rx(self, node: int,
               stream: RxStream | WindowReceiver) -> RxStream | WindowReceiver:
        """Register a stream received from node ``node`` (it follows that node's syncs)."""
        self._rx.setdefault(node, []).append(stream)
        return stream
