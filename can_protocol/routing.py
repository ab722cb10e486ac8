"""The routed receive of one end of the bus: look up, decode, call, fall back, reject.

Both ends take a received frame the same way. Its arbitration id is looked up once in the
receiver's routes (:meth:`Receiver.routes`): the stream's accepting decoder and the
handler of its frame type, bound once per id. A frame that decoder accepts goes straight
to the handler. Any other frame takes the receiver's general path
(:meth:`Receiver.decode`), which finds the rejection and counts it; an integrity
rejection (CRC, counter, length, ...) is handed to ``on_reject``, the others (an id of no
stream, a frame of no contract) are dropped. A decoded value whose type has no handler is
dropped (the receiver has counted it as accepted).

Ids of a framing outside the contract (a drive family's own frames) can be routed to a
raw handler before the receiver sees them: ``raw_ids`` with ``raw_extended`` (a frame
with the same number but the other id length is not theirs).

On an authenticated bus a ``gate`` (the secure node) puts its admission into the routes
(:mod:`can_protocol.secoc.routes`: verify and decode in the one call) and its general
path in front of the receiver's.

>>> import can_protocol as cp
>>> bus = cp.BusConfig()
>>> seen, rejected = [], []
>>> router = Router(cp.Receiver(bus), {cp.ArmCmd: lambda v, now: seen.append(v.command)},
...                 lambda exc, now: rejected.append(exc.reason))
>>> tx = cp.Sender(bus, own_node=bus.bench)
>>> router.handle(tx.arm_cmd(bus.controller, cp.ArmCommand.ARM), 0.0)
>>> seen
[<ArmCommand.ARM: 1>]
>>> bad = tx.arm_cmd(bus.controller, cp.ArmCommand.DISARM)
>>> bad.data[-1] ^= 0xFF
>>> router.handle(bad, 0.1)
>>> rejected
[<RejectReason.CRC: 'crc'>]
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from typing import Any, Protocol

import can

from can_protocol.dispatch import Dispatcher, Handler
from can_protocol.errors import FrameRejected
from can_protocol.receiver import Receiver

__all__ = ["Gate", "RawHandler", "RejectHandler", "Router"]

#: ``on_reject(exc, now)``: an integrity rejection found by the receiver's general path.
RejectHandler = Callable[[FrameRejected, float], None]
#: ``raw(msg, now)``: a frame of ``raw_ids``, not decoded by the receiver.
RawHandler = Callable[[can.Message, float], None]


class Gate(Protocol):
    """What a router's gate does (an authenticated bus's secure node,
    :class:`can_protocol.secoc.node.SecureNode`): its admission folded into the routes,
    and its general path in front of the receiver's."""

    def secure_routes(self, routes: dict[int, Any], receiver: Receiver) -> dict[int, Any]:
        """``routes`` with the gate's admission in them (a route's None: general path)."""
        ...

    def admit_checked(self, msg: can.Message) -> can.Message | None:
        """The frame the receiver should take for ``msg`` (None: refused or held)."""
        ...


class Router:
    """One end's receive: ``handlers`` by frame type over ``receiver``'s routes.

    Parameters
    ----------
    receiver : the E2E receiver whose streams are routed (its counters advance here).
    handlers : ``{frame type: handler(value, now)}``; a type without an entry is routed
        to its nearest registered base class, or dropped (:class:`Dispatcher`).
    on_reject : called with each integrity rejection and the frame's receive time.
    raw_ids, raw_extended, raw : frames of ``raw_ids`` with that id length go to ``raw``
        before the receiver (none by default).

    :meth:`handle` and :meth:`handle_all` are the whole interface; a caller may hold the
    bound methods (they read the tables on each call, so :attr:`routes` may be edited).
    """

    __slots__ = ("routes", "_dispatch", "_decode", "_on_reject", "_raw_ids", "_raw_ext",
                 "_raw", "_admit", "handle")

    def __init__(self, receiver: Receiver, handlers: Mapping[type, Handler],
                 on_reject: RejectHandler, *, raw_ids: Iterable[int] = (),
                 raw_extended: bool = False, raw: RawHandler | None = None,
                 gate: Gate | None = None) -> None:
        dispatcher = Dispatcher(handlers)
        self._dispatch = dispatcher.route
        self._decode = receiver.decode
        self._on_reject = on_reject
        routes = receiver.routes(dispatcher.handler_for)
        self._admit: Callable[[can.Message], can.Message | None] | None = None
        if gate is not None:
            routes = gate.secure_routes(routes, receiver)
            self._admit = gate.admit_checked
        #: per id of the contract: (accepting decoder, handler or None), see the module
        self.routes: dict[int, tuple[Callable[[can.Message], Any], Handler | None]] = routes
        self._raw_ids = frozenset(raw_ids)
        self._raw_ext = bool(raw_extended)
        if self._raw_ids and raw is None:
            raise ValueError("Router: raw_ids given without a raw handler")
        self._raw = raw
        # without raw ids a frame skips their test: the contract's path is the whole call
        self.handle: Callable[[can.Message, float], None] = \
            self._handle_raw_first if self._raw_ids else self._handle_contract

    def handle_all(self, msgs: Iterable[can.Message], now: float) -> None:
        """Route each of ``msgs`` in order, all at ``now`` (the tables looked up once)."""
        raw_ids, raw_ext, raw = self._raw_ids, self._raw_ext, self._raw
        get, slow = self.routes.get, self._checked
        # handle's steps written out in the loop: a frame of the batch costs no call of its own
        for msg in msgs:
            fid = msg.arbitration_id
            if fid in raw_ids and msg.is_extended_id == raw_ext:
                raw(msg, now)
                continue
            route = get(fid)
            if route is not None:
                value = route[0](msg)
                if value is not None:
                    take = route[1]
                    if take is not None:
                        take(value, now)
                    continue
            slow(msg, now)

    def _handle_contract(self, msg: can.Message, now: float) -> None:
        route = self.routes.get(msg.arbitration_id)
        if route is not None:
            value = route[0](msg)
            if value is not None:
                take = route[1]
                if take is not None:
                    take(value, now)
                return
        self._checked(msg, now)

    def _handle_raw_first(self, msg: can.Message, now: float) -> None:
        if msg.arbitration_id in self._raw_ids and msg.is_extended_id == self._raw_ext:
            self._raw(msg, now)
            return
        self._handle_contract(msg, now)

    def _checked(self, msg: can.Message, now: float) -> None:
        # the gate's and then the receiver's general path: the value, or the refusal or
        # the rejection found and counted
        admit = self._admit
        if admit is not None:
            msg = admit(msg)
            if msg is None:
                return
        try:
            value = self._decode(msg)
        except FrameRejected as exc:
            if exc.reason.integrity:
                self._on_reject(exc, now)
            return
        self._dispatch(value, now)
