"""The receiving side of :class:`~can_protocol.secoc.node.SecureNode`: every received frame
admitted (verified, observed for its window, held for its PDU) or refused, the outcome
reported as an :class:`~can_protocol.secoc.node_parts.AuthEvent`.

Per identifier of a covered, in-frame or authenticator frame a handler does only what an
accepted frame needs (the hot path: a MAC per frame on CAN FD, a covered frame per stream
and period on classic CAN): the router's route of :mod:`can_protocol.secoc.routes`, with
the admitted frame as its value; anything else takes the general path, which finds and
reports the outcome.
"""


from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import can

from can_protocol.secoc.node_parts import AuthEvent, Remote, make_message
from can_protocol.secoc.pdu import RxStream
from can_protocol.secoc.routes import covered_route, in_frame_route, secure_routes
from can_protocol.secoc.status import AuthStatus

__all__ = ["Admission"]


def _contract_frame(msg: can.Message) -> can.Message | None:
    # a covered frame is the contract's as it came (its other id length is not)
    return None if msg.is_extended_id else msg

_OK, _PENDING = AuthStatus.OK, AuthStatus.PENDING
_UNAUTHENTICATED = AuthStatus.UNAUTHENTICATED


class Admission:
    """The receive path of a secure node (mixed into :class:`SecureNode`, whose
    constructor builds the tables it reads: ``_rx``, ``_rx_manager``, ``_own_ids``,
    ``_counts``, ``events``)."""

    def _fast_handlers(self) -> dict[int, object]:
        # per id of a covered or in-frame message, a handler doing only what an accepted
        # frame needs; anything else it hands to _admit
        fast = {}
        for fid, (kind, remote, spec) in self._rx.items():
            if kind == "window":
                fast[fid] = self._window_handler(remote, spec)
            elif kind == "in_frame":
                fast[fid] = self._in_frame_handler(remote, spec[1])
            elif kind == "window_auth":
                fast[fid] = self._authenticator_handler(remote)
        return fast

    def _authenticator_handler(self, remote: Remote):
        name, slow = remote.name, self._admit

        def authenticator(msg: can.Message) -> None:
            if msg.is_extended_id:
                return slow(msg)
            self.last_status = self.authenticator_checked(remote, bytes(msg.data))
            self.last_sender = name
            return None

        return authenticator

    def authenticator_checked(self, remote: Remote, data: bytes) -> AuthStatus:
        """A stream authenticator from ``remote`` checked against its window: the outcome
        counted, and reported unless OK."""
        result = remote.window.check(self._rx_manager.engine_for(remote.node), data)
        status = result.status
        if status is _OK:
            self._n_ok += 1
        else:
            self._counts[status] += 1
            self._event(status, remote, f"AuthWindow_{remote.name}", result.frames)
        return status

    def _window_handler(self, remote: Remote, spec):
        # the router's route (can_protocol.secoc.routes) with the frame as its value
        route = covered_route(self, remote, spec, _contract_frame)
        name, slow = remote.name, self._admit

        def covered(msg: can.Message) -> can.Message | None:
            if route(msg) is None:
                return slow(msg)
            self.last_status, self.last_sender = _PENDING, name
            return msg

        return covered

    def _in_frame_handler(self, remote: Remote, stream: RxStream):
        # the router's route for the contract's 8-bit FV (can_protocol.secoc.routes) with
        # the authentic payload in a new frame as its value; anything but an accepted
        # frame takes the general path, which finds and reports the outcome
        manager = self._rx_manager
        node, name, fd, slow = remote.node, remote.name, self.fd, self._admit
        if stream.fv_bits != 8:
            verify = stream.verify

            def general(msg: can.Message) -> can.Message | None:
                engine = manager.engine_for(node)
                if engine is None or msg.is_extended_id:
                    return slow(msg)
                verified = verify(engine, bytes(msg.data))
                if verified[0] is not _OK:
                    return self._refused(verified[0], remote, msg)
                self.last_status, self.last_sender = _OK, name
                self._n_ok += 1
                return make_message(msg.arbitration_id, verified[1], fd, msg.timestamp)

            return general
        dlc = stream.dlc

        def plain_frame(msg: can.Message) -> can.Message | None:
            # a new frame, not the received one changed: a recorder may still hold that
            if msg.is_extended_id:
                return None
            return make_message(msg.arbitration_id, bytes(msg.data[:dlc]), fd, msg.timestamp)

        route = in_frame_route(self, remote, stream, plain_frame)

        def in_frame(msg: can.Message) -> can.Message | None:
            plain = route(msg)
            if plain is None:
                return slow(msg)
            self.last_status, self.last_sender = _OK, name
            return plain

        return in_frame

    def _refused(self, status: AuthStatus, remote: Remote, msg: can.Message) -> None:
        self.last_status, self.last_sender = status, remote.name
        self._counts[status] += 1
        self._event(status, remote, self._rx[msg.arbitration_id][2][0].name)
        return None

    def admit(self, msg: can.Message) -> can.Message | None:
        """The frame the contract's receiver should see for ``msg``, or None."""
        fast = self._fast.get(msg.arbitration_id)
        if fast is not None:
            return fast(msg)
        return self._admit(msg)

    def admit_all(self, msgs: Iterable[can.Message]) -> list[can.Message]:
        """:meth:`admit` of each of ``msgs``, in order: the frames it returned."""
        fast, slow = self._fast.get, self._admit
        out = []
        append = out.append
        for msg in msgs:
            handler = fast(msg.arbitration_id)
            plain = handler(msg) if handler is not None else slow(msg)
            if plain is not None:
                append(plain)
        return out

    def secure_routes(self, routes: dict[int, Any], receiver: Any) -> dict[int, Any]:
        """A router's ``routes`` with this node's admission folded in
        (:func:`can_protocol.secoc.routes.secure_routes`; the router's gate)."""
        return secure_routes(self, routes, receiver)

    def admit_checked(self, msg: can.Message) -> can.Message | None:
        """:meth:`admit`'s general path (every outcome found, counted and reported): the
        router's gate for the frames its routes did not take."""
        return self._admit(msg)

    def _admit(self, msg: can.Message) -> can.Message | None:
        entry = self._rx.get(msg.arbitration_id)
        if entry is None or msg.is_extended_id:
            self.last_status = self.last_sender = None
            if msg.arbitration_id in self._own_ids:
                return None            # our own authentication frames (a loopback)
            return msg                 # not the contract's (a drive family's framing)
        kind, remote, spec = entry
        self.last_sender = remote.name
        counts = self._counts
        if kind == "window":
            window = remote.window
            status = window.observe(spec.data_id, bytes(msg.data))
            self.last_status = counted = status
            counts[counted] += 1
            if status is _PENDING:
                return msg
            self._event(status, remote, spec.name)
            return None
        if kind == "in_frame":
            spec, stream = spec
            verified = stream.verify(self._rx_manager.engine_for(remote.node),
                                     bytes(msg.data))
            status = verified.status
            self.last_status = counted = status
            counts[counted] += 1
            if status is _OK:
                return make_message(msg.arbitration_id, verified.payload, self.fd,
                                msg.timestamp)
            self._event(status, remote, spec.name)
            return None
        if kind == "none":
            self.last_status = counted = _OK
            counts[counted] += 1
            return msg
        if kind == "separate":
            spec, held = spec
            if self._rx_manager.engine_for(remote.node) is None:
                self.last_status = counted = _UNAUTHENTICATED
                counts[counted] += 1
                self._event(_UNAUTHENTICATED, remote, spec.name)
                return None
            self.last_status = counted = held.hold(bytes(msg.data))
            counts[counted] += 1
            return None
        if kind == "pdu":
            data = bytes(msg.data)
            entry = spec.get(data[0]) if data else None
            if entry is None:
                self.last_status = counted = _UNAUTHENTICATED
                counts[counted] += 1
                self._event(_UNAUTHENTICATED, remote, f"AuthPdu_{remote.name}")
                return None
            held, fid = entry
            verified = held.release(self._rx_manager.engine_for(remote.node), data)
            self.last_status = counted = verified.status
            counts[counted] += 1
            if verified.status is _OK:
                return make_message(fid, verified.payload, self.fd, msg.timestamp)
            self._event(verified.status, remote, f"AuthPdu_{remote.name}")
            return None
        if kind == "window_auth":
            self.last_status = self.authenticator_checked(remote, bytes(msg.data))
            return None
        # a freshness sync
        result = self._rx_manager.on_sync(remote.node, bytes(msg.data))
        self.last_status = counted = result.status
        counts[counted] += 1
        if result.status is _OK:
            if result.request:
                self._answer = True
        else:
            self._event(result.status, remote, f"FreshnessSync_{remote.name}")
        return None

    def _event(self, status: AuthStatus, remote: Remote, name: str,
               frames: int = 0) -> None:
        self.events.append(AuthEvent(status, remote.name, name, frames,
                                     self._rx_manager.engine_for(remote.node) is not None))

    def frame_ids(self, kind: str) -> set[int]:
        """The received identifiers of one kind: ``sync``, ``window_auth`` (stream
        authenticators), ``pdu``, ``in_frame``, ``separate``, ``window``, ``none``."""
        return {fid for fid, entry in self._rx.items() if entry[0] == kind}

    def peek(self, msg: can.Message) -> bytes | None:
        """The authentic payload ``msg`` would have if it were admitted now, without
        admitting it (nothing changes): None when it would not verify. A ``Window``
        frame's payload is its data (it verifies only at its authenticator)."""
        entry = self._rx.get(msg.arbitration_id)
        if entry is None or msg.is_extended_id:
            return None
        kind, remote, spec = entry
        if kind in ("window", "none"):
            return bytes(msg.data)
        if kind != "in_frame":
            return None
        stream = spec[1]
        latest = stream.freshness.latest
        verified = stream.verify(self._rx_manager.engine_for(remote.node), bytes(msg.data))
        stream.freshness.latest = latest
        return verified.payload if verified.status is _OK else None

    def drain(self) -> list[AuthEvent]:
        """The events since the last call (and forget them)."""
        events, self.events = self.events, []
        return events

    def pending_answer(self) -> bool:
        """Whether a restarted node asked for new trips (sent with the next frames)."""
        return self._answer
