"""Admission folded into a router's routes: one call per accepted frame, no new frame.

A :class:`~can_protocol.routing.Router` looks a received frame's id up once and calls
the route's decoder. With a secure node as its gate (:func:`secure_routes`), the route
of every identifier the node admits does the admission and the decode in that one call:

* an in-frame frame (CAN FD: a MAC in every frame; the ArmCmd on classic CAN): the
  freshness value rebuilt from its low byte, the truncated MAC compared, then the payload
  decoded where it lies in front of the trailer
  (:meth:`~can_protocol.receiver.Receiver.secured_route_decoder`); the freshness value
  is accepted only once the decode accepted the payload too;
* a covered frame (classic CAN's stream windows): decoded, then added to its window
  (PENDING until the stream authenticator);
* a stream authenticator: checked, handled (no value to route);
* a frame of no scheme (the E-stop): decoded and counted.

Anything else (a frame that fails a check, a held frame and its cryptographic PDU, a
sync, a frame before its sender's sync) returns None from its route and takes the
router's general path: :meth:`Admission.admit_checked` finds, counts and reports the
outcome, then the receiver's general decode takes what it let through. So a route
changes nothing that the general path would not have changed for an accepted frame, and
every refusal is reported by the one general path. (The routes count what they accept,
:attr:`SecureNode.counts`; ``last_status`` and ``last_sender`` are :meth:`admit`'s, for
a monitor that reports frame by frame.)
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import can

from can_protocol.secoc.freshness import COUNTER_BITS
from can_protocol.secoc.node_parts import Remote
from can_protocol.secoc.pdu import RxStream
from can_protocol.secoc.status import AuthStatus

__all__ = ["HANDLED", "secure_routes"]

_OK = AuthStatus.OK
Decoder = Callable[[can.Message], Any]
Route = tuple[Decoder, Any]

#: what an authenticator's route returns: handled here, nothing to hand on (its route
#: has no handler)
HANDLED = True


def secure_routes(node: Any, routes: dict[int, Route], receiver: Any) -> dict[int, Route]:
    """``routes`` (a router's, :meth:`Receiver.routes`) with ``node``'s admission in
    every route of an identifier it admits (module docstring); the identifiers that only
    its general path takes (held frames, PDUs, syncs, the node's own authentication
    frames) without a route."""
    out = dict(routes)
    for fid, (kind, remote, spec) in node._rx.items():
        route = routes.get(fid)
        if kind == "window_auth":
            out[fid] = (_authenticator(node, remote), None)
        elif route is None:
            out.pop(fid, None)
        elif kind == "in_frame" and spec[1].fv_bits == 8:
            stream = spec[1]
            decode = receiver.secured_route_decoder(fid, stream.size)
            out[fid] = (_in_frame(node, remote, stream, decode), route[1])
        elif kind == "window":
            out[fid] = (_covered(node, remote, spec, route[0]), route[1])
        elif kind == "none":
            out[fid] = (_plain(node, remote, route[0]), route[1])
        else:
            out.pop(fid, None)
    for fid in node._own_ids:
        out.pop(fid, None)
    return out


def _in_frame(node: Any, remote: Remote, stream: RxStream, decode: Decoder) -> Decoder:
    # RxStream.verify for the contract's 8-bit FV written out, then the in-place decode
    engines, peer = node._rx_manager.rx_engines, remote.node
    rx = stream.freshness
    size, dlc = stream.size, stream.dlc
    end = dlc + 1 + stream.mac_bits // 8
    prefix, mac_bytes = stream._prefix, end - dlc - 1
    padding = bytes(size - end)
    counter_bits = COUNTER_BITS

    def in_frame(msg: can.Message) -> Any:
        engine = engines.get(peer)
        data = msg.data
        latest = rx.latest
        if (engine is None or latest is None or len(data) != size
                or data[end:] != padding):
            return None
        fv = (latest & -256) | data[dlc]
        if fv <= latest:
            fv += 256
        if fv - latest > rx.window or fv >> counter_bits != rx.trip:
            return None
        if engine.tag(prefix + data[:dlc] + fv.to_bytes(8, "big"))[:mac_bytes] \
                != data[dlc + 1:end]:
            return None
        value = decode(msg)
        if value is None:
            return None
        rx.latest = fv
        node._n_ok += 1
        return value

    return in_frame


def _covered(node: Any, remote: Remote, spec: Any, decode: Decoder) -> Decoder:
    window = remote.window
    inner = window._window
    add = inner.data[spec.data_id].chunks.append
    freshness, bound = window.freshness, window.max_frames

    def covered(msg: can.Message) -> Any:
        if inner.frames >= bound or freshness.latest is None:
            return None
        value = decode(msg)
        if value is None:
            return None
        add(bytes(msg.data))    # a copy: the frame is not ours to keep
        inner.frames += 1
        node._n_pending += 1
        return value

    return covered


def _plain(node: Any, remote: Remote, decode: Decoder) -> Decoder:
    def plain(msg: can.Message) -> Any:
        value = decode(msg)
        if value is not None:
            node._n_ok += 1
        return value

    return plain


def _authenticator(node: Any, remote: Remote) -> Decoder:
    engines, peer, name = node._rx_manager.rx_engines, remote.node, remote.name
    check = remote.window.check

    def authenticator(msg: can.Message) -> Any:
        if msg.is_extended_id:
            return None
        result = check(engines.get(peer), bytes(msg.data))
        status = result[0]
        if status is _OK:
            node._n_ok += 1
            return HANDLED
        node._counts[status] += 1
        node._event(status, remote, f"AuthWindow_{name}", result[1])
        return HANDLED

    return authenticator
