"""One process's authenticated side of the bus: frames in, frames out, no clock.

:class:`SecureNode` applies the contract's authentication (``sphere.dbc``'s SecOC
attributes, :func:`~can_protocol.secoc.contract.auth_table`) to the frames of the roles a
process plays (the controller plays ``Controller``; the emulator ``MotorCtrl0``,
``MotorCtrl1``, ``Imu``, ``Localizer`` and ``Bench``; ``firmware-py command`` plays
``Bench``):

* :meth:`SecureNode.protect` takes the frames the process is about to send, in order, and
  returns what goes on the bus: in-frame trailers appended, a cryptographic PDU after
  each ``Separate`` frame, the ``Window`` frames covered, the freshness syncs due first;
* :meth:`SecureNode.end_period` closes a control period (every ``SecOCWindowPeriods``
  the roles' stream authenticators);
* :meth:`SecureNode.admit` takes one received frame and returns the frame the contract's
  receiver should see (the authentic payload of a verified frame, a covered frame as it
  came, a held frame once its PDU verified it), or None (dropped, or held). Every
  outcome other than OK and PENDING is an :class:`AuthEvent` in :attr:`events`, which the
  host drains and acts on (the controller: a failed window is a fault, a refused
  command is counted against the stream, docs/protocol.md "Authentication").

Frames the contract does not describe (a drive family's own framing) pass through both
ways unchanged: drives that cannot check a MAC are the trust boundary of docs/drives.md.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Sequence
from pathlib import Path

import can

from can_protocol.ids import BusConfig
from can_protocol.secoc.admission import Admission
from can_protocol.secoc.contract import AUTH_FUNCTIONS, Scheme, window_periods
from can_protocol.secoc.freshness import COUNTER_BITS
from can_protocol.secoc.keys import KeyRing, load_key_file
from can_protocol.secoc.manager import FreshnessManager
from can_protocol.secoc.node_parts import (
    ROLES,
    AuthEvent,
    Remote,
    auth_frame_id,
    contract_table,
    make_message,
    role_nodes,
)
from can_protocol.secoc.pdu import HeldPdu, RxStream, TxStream, secured_length
from can_protocol.secoc.status import AuthStatus
from can_protocol.secoc.window import WindowReceiver, WindowSender

__all__ = ["ROLES", "AuthEvent", "SecureNode", "auth_frame_id", "contract_table",
           "open_secure_node", "role_nodes"]

_OK, _PENDING = AuthStatus.OK, AuthStatus.PENDING
_WINDOW, _IN_FRAME = Scheme.WINDOW, Scheme.IN_FRAME
_LOW = tuple(bytes((i,)) for i in range(256))
# receivers hold a window of at most this many frames per covered message and period
_FRAMES_PER_PERIOD = 2


class SecureNode(Admission):
    """The authenticated frames of the roles ``roles`` on ``bus`` (module docstring).

    Parameters
    ----------
    roles : the roles this process plays (:data:`ROLES`), the first one receiving; none
        for a monitor that only verifies (a trace's frames, the console).
    bus : node ids and the variant (``bus.fd``).
    keys : the key file's keys (senders use the current one).
    state_dir : one freshness file per role (``<role>.json``), persisted before use.
    create : start from no freshness file (a node set up for the first time, or a
        throwaway bench); otherwise a missing file is an error.
    """

    def __init__(self, roles: Sequence[str], bus: BusConfig, keys: KeyRing,
                 state_dir: str | Path, *, create: bool = False) -> None:
        unknown = [r for r in roles if r not in ROLES]
        if unknown:
            raise ValueError(f"roles must be among {ROLES}, got {list(roles)!r}")
        self.roles = tuple(roles)
        self.bus = bus
        self.fd = bus.fd
        table = contract_table(bus)
        nodes = role_nodes(bus)
        state_dir = Path(state_dir)
        if create:
            state_dir.mkdir(mode=0o700, parents=True, exist_ok=True)
        self.managers = {r: FreshnessManager(nodes[r], keys, state_dir / f"{r}.json",
                                             create=create) for r in self.roles}
        self._rx_manager = (self.managers[self.roles[0]] if self.roles else
                            FreshnessManager(0, keys, state_dir / "monitor.json",
                                             create=create))
        self.periods_per_window = window_periods()
        self._period = 0
        # sending: per frame id (scheme, tx stream or window sender, data id)
        self._tx: dict[int, tuple[Scheme, TxStream | WindowSender, int, int]] = {}
        self._windows: list[tuple[str, WindowSender, int]] = []
        for role in self.roles:
            manager = self.managers[role]
            covered = [s for s in table.values() if s.sender == role
                       and s.scheme is Scheme.WINDOW]
            sender = None
            if covered:
                sender = WindowSender(auth_frame_id("AuthWindow", nodes[role]),
                                      tuple(s.data_id for s in covered))
                manager.add_tx(sender)
                self._windows.append((role, sender, auth_frame_id("AuthWindow",
                                                                  nodes[role])))
            for spec in table.values():
                if spec.sender != role or spec.scheme is Scheme.NONE:
                    continue
                if spec.scheme is Scheme.WINDOW:
                    # the window's stream of this message, appended to directly
                    inner = sender._window
                    self._tx[spec.frame_id] = (Scheme.WINDOW, inner, inner.data[spec.data_id],
                                               0)
                else:
                    stream = TxStream(spec.data_id, spec.mac_bits, spec.fv_bits, self.fd)
                    manager.add_tx(stream)
                    if spec.scheme is Scheme.IN_FRAME:
                        # (scheme, stream, MAC bytes, padding): the fast form, for an
                        # 8-bit FV; padding None: the general one
                        n = spec.dlc + 1 + spec.mac_bits // 8
                        pad = bytes(secured_length(spec.dlc, spec.mac_bits, spec.fv_bits,
                                                   self.fd) - n)
                        self._tx[spec.frame_id] = (spec.scheme, stream, spec.mac_bits // 8,
                                                   pad if spec.fv_bits == 8 else None)
                    else:
                        self._tx[spec.frame_id] = (spec.scheme, stream, spec.data_id,
                                                   auth_frame_id("AuthPdu", nodes[role]))
        # receiving: every frame of the other roles
        self._remotes: dict[str, Remote] = {r: Remote(r, nodes[r]) for r in ROLES
                                             if r not in self.roles}
        rx = self._rx_manager
        self._rx: dict[int, tuple] = {}
        held_by_pdu: dict[int, dict[int, HeldPdu]] = {}
        for name, remote in self._remotes.items():
            covered = [s for s in table.values() if s.sender == name
                       and s.scheme is Scheme.WINDOW]
            if covered:
                remote.window_id = auth_frame_id("AuthWindow", remote.node)
                remote.window = WindowReceiver(
                    remote.window_id, tuple(s.data_id for s in covered),
                    _FRAMES_PER_PERIOD * self.periods_per_window * len(covered))
                rx.add_rx(remote.node, remote.window)
                self._rx[remote.window_id] = ("window_auth", remote, None)
            for spec in table.values():
                if spec.sender != name:
                    continue
                if spec.scheme is Scheme.NONE:
                    self._rx[spec.frame_id] = ("none", remote, spec)
                elif spec.scheme is Scheme.WINDOW:
                    self._rx[spec.frame_id] = ("window", remote, spec)
                else:
                    stream = RxStream(spec.data_id, spec.dlc, spec.mac_bits, spec.fv_bits,
                                      self.fd)
                    rx.add_rx(remote.node, stream)
                    if spec.scheme is Scheme.IN_FRAME:
                        self._rx[spec.frame_id] = ("in_frame", remote, (spec, stream))
                    else:
                        held = HeldPdu(stream, spec.frame_id >> 6)
                        pdu_id = auth_frame_id("AuthPdu", remote.node)
                        held_by_pdu.setdefault(pdu_id, {})[held.link] = (held,
                                                                         spec.frame_id)
                        self._rx[spec.frame_id] = ("separate", remote, (spec, held))
            self._rx[auth_frame_id("FreshnessSync", remote.node)] = ("sync", remote, None)
        for pdu_id, held in held_by_pdu.items():
            remote = next(r for r in self._remotes.values()
                          if auth_frame_id("AuthPdu", r.node) == pdu_id)
            self._rx[pdu_id] = ("pdu", remote, held)
        self._own_ids = {auth_frame_id(k, nodes[r]) for r in self.roles
                         for k in AUTH_FUNCTIONS}
        self._fast = self._fast_handlers()
        #: what was not accepted since the host last drained it
        self.events: list[AuthEvent] = []
        # received frames per outcome; the hot paths' outcomes (a covered frame pending, an
        # in-frame frame verified) in plain ints (an enum's hash is a Python call)
        self._counts: Counter[AuthStatus] = Counter()
        self._n_pending = 0
        self._n_ok = 0
        #: the outcome of the last admitted frame and the role it claims to come from
        #: (None: a frame the contract does not describe)
        self.last_status: AuthStatus | None = None
        self.last_sender: str | None = None
        self._syncs: list[can.Message] = []
        self._answer = False
        self.started = False

    @property
    def counts(self) -> Counter[AuthStatus]:
        """Received frames per outcome (``AuthStatus``) since construction."""
        counts = Counter(self._counts)
        counts[_PENDING] += self._n_pending
        counts[_OK] += self._n_ok
        return +counts

    # -- set-up and resynchronisation ---------------------------------------------------
    def start(self, timestamp: float = 0.0, request: bool = True) -> list[can.Message]:
        """A new trip of every role (persisted first), each asking the others for theirs
        (``request``; a node that only sends, such as a one-shot operator command, need
        not): the syncs to send before anything else (also after a bus-off)."""
        out = self._flush(timestamp)
        nodes = role_nodes(self.bus)
        for role, manager in self.managers.items():
            out.append(make_message(auth_frame_id("FreshnessSync", nodes[role]),
                                manager.begin_trip(request=request), self.fd, timestamp))
        self._answer = False
        self.started = True
        return out

    def synced(self, role: str) -> bool:
        """Whether a trip of ``role`` has been accepted in this process."""
        remote = self._remotes.get(role)
        return remote is not None and self._rx_manager.engine_for(remote.node) is not None

    def flush(self, timestamp: float = 0.0) -> list[can.Message]:
        """The authenticators of the open windows that hold frames (before a stop)."""
        return self._flush(timestamp)

    def _flush(self, timestamp: float) -> list[can.Message]:
        # an open window is closed (its authenticator sent) before a new trip begins
        out = []
        for _, sender, fid in self._windows:
            if sender.frames:
                out.append(make_message(fid, sender.authenticator(
                    self._rx_manager.tx_engine), self.fd, timestamp))
        return out

    # -- sending ------------------------------------------------------------------------
    def protect(self, frames: Iterable[can.Message], *,
                in_place: bool = False) -> list[can.Message]:
        """The frames to put on the bus for ``frames`` (in order), secured.

        ``in_place``: an in-frame frame gets its secured data in the frame itself rather
        than in a new one (for a sender whose frames were just made for this and are held
        by nobody else: the controller's own)."""
        out: list[can.Message] = []
        if self._answer:
            out += self._answer_request(0.0)
        engine = self._rx_manager.tx_engine
        tx = self._tx
        fd = self.fd
        for msg in frames:
            entry = tx.get(msg.arbitration_id)
            if entry is None or msg.is_extended_id:
                out.append(msg)
                continue
            scheme, stream, data_id, pdu_id = entry
            if scheme is _WINDOW:            # (the window, this message's stream in it)
                data_id.chunks.append(bytes(msg.data))  # as sent, whatever the frame
                stream.frames += 1
                out.append(msg)
                continue
            payload = bytes(msg.data)
            if scheme is _IN_FRAME:
                if pdu_id is not None:   # (MAC bytes, padding): the fast form, 8-bit FV
                    fresh = stream.freshness
                    fv = fresh.trip << COUNTER_BITS | fresh.counter
                    fresh.counter += 1
                    tag = engine.tag(stream._prefix + payload + fv.to_bytes(8, "big"))
                    data = payload + _LOW[fv & 0xFF] + tag[:data_id] + pdu_id
                else:
                    data = stream.secure(engine, payload)
                if in_place:
                    msg.data = bytearray(data)
                    msg.dlc = len(data)
                    msg.is_fd = msg.bitrate_switch = fd
                    out.append(msg)
                else:
                    out.append(make_message(msg.arbitration_id, data, fd, msg.timestamp))
            else:  # SEPARATE: the frame, then its cryptographic PDU
                out.append(msg)
                link = bytes((msg.arbitration_id >> 6,))
                out.append(make_message(pdu_id, link + stream.trailer(engine, payload), fd,
                                    msg.timestamp))
        return out

    def end_period(self, timestamp: float = 0.0) -> list[can.Message]:
        """One control period done: every ``periods_per_window`` the authenticators."""
        self._period += 1
        if self._period < self.periods_per_window:
            return []
        self._period = 0
        engine = self._rx_manager.tx_engine
        return [make_message(fid, sender.authenticator(engine), self.fd, timestamp)
                for _, sender, fid in self._windows]

    def _answer_request(self, timestamp: float) -> list[can.Message]:
        # another node restarted and asked: every role starts a trip of its own
        self._answer = False
        out = self._flush(timestamp)
        nodes = role_nodes(self.bus)
        for role, manager in self.managers.items():
            out.append(make_message(auth_frame_id("FreshnessSync", nodes[role]),
                                manager.begin_trip(request=False), self.fd, timestamp))
        return out


def open_secure_node(roles: Sequence[str], bus: BusConfig, key_file: str | Path,
                     state_dir: str | Path, *, create: bool = False) -> SecureNode:
    """A :class:`SecureNode` from the key file and the freshness folder on disk.

    Raises :class:`~can_protocol.secoc.keys.KeyFileError` (a key file missing,
    unreadable, readable by others or malformed) or
    :class:`~can_protocol.secoc.store.FreshnessStateError` (no freshness file and not
    ``create``), each naming the file and never a key byte.
    """
    return SecureNode(roles, bus, load_key_file(key_file), state_dir, create=create)
