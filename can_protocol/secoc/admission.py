"""The receiving side of :class:`~can_protocol.secoc.node.SecureNode`: every received frame
admitted (verified, observed for its window, held for its PDU) or refused, the outcome
reported as an :class:`~can_protocol.secoc.node_parts.AuthEvent`.

Per identifier of a covered, in-frame or authenticator frame a handler does only what an
accepted frame needs (the hot path: a MAC per frame on CAN FD, a covered frame per stream
and period on classic CAN); anything else takes the general path, which finds and
reports the outcome.
"""


from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import can

from can_protocol.secoc.freshness import COUNTER_BITS
from can_protocol.secoc.node_parts import AuthEvent, Remote, make_message
from can_protocol.secoc.pdu import RxStream
from can_protocol.secoc.routes import secure_routes
from can_protocol.secoc.status import AuthStatus

__all__ = ["Admission"]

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
        manager, node, name = self._rx_manager, remote.node, remote.name
        check, slow = remote.window.check, self._admit

        def authenticator(msg: can.Message) -> None:
            if msg.is_extended_id:
                return slow(msg)
            result = check(manager.engine_for(node), bytes(msg.data))
            status = result[0]
            self.last_status, self.last_sender = status, name
            if status is _OK:
                self._n_ok += 1
                return None
            self._counts[status] += 1
            self._event(status, remote, f"AuthWindow_{name}", result[1])
            return None

        return authenticator

    def _window_handler(self, remote: Remote, spec):
        inner = remote.window._window
        add = inner.data[spec.data_id].chunks.append
        freshness = remote.window.freshness
        bound = remote.window.max_frames
        name = remote.name
        slow = self._admit

        def covered(msg: can.Message) -> can.Message | None:
            if inner.frames >= bound or freshness.latest is None or msg.is_extended_id:
                return slow(msg)
            add(bytes(msg.data))
            inner.frames += 1
            self.last_status = _PENDING
            self.last_sender = name
            self._n_pending += 1
            return msg

        return covered

    def _in_frame_handler(self, remote: Remote, stream: RxStream):
        # RxStream.verify for the contract's 8-bit FV, inline (a MAC per frame on CAN FD:
        # the calls around the CMAC cost more than the CMAC); anything but an accepted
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
        rx = stream.freshness
        size, dlc, end = stream.size, stream.dlc, stream.dlc + 1 + stream.mac_bits // 8
        prefix, padded = stream._prefix, end != stream.size
        counter_bits = COUNTER_BITS

        def in_frame(msg: can.Message) -> can.Message | None:
            engine = manager.engine_for(node)
            data = msg.data
            latest = rx.latest
            if (engine is None or latest is None or len(data) != size or msg.is_extended_id
                    or (padded and any(data[end:]))):
                return slow(msg)
            fv = (latest & -256) | data[dlc]
            if fv <= latest:
                fv += 256
            if fv - latest > rx.window or fv >> counter_bits != rx.trip:
                return slow(msg)
            payload = bytes(data[:dlc])
            if engine.tag(prefix + payload + fv.to_bytes(8, "big"))[:end - dlc - 1] \
                    != data[dlc + 1:end]:
                return slow(msg)
            rx.latest = fv
            self.last_status, self.last_sender = _OK, name
            self._n_ok += 1
            # a new frame, not the received one changed: a recorder may still hold that
            return make_message(msg.arbitration_id, payload, fd, msg.timestamp)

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
            result = remote.window.check(self._rx_manager.engine_for(remote.node),
                                         bytes(msg.data))
            self.last_status = counted = result.status
            counts[counted] += 1
            if result.status is not _OK:
                self._event(result.status, remote, f"AuthWindow_{remote.name}",
                            result.frames)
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
