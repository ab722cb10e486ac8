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

__all__ = ["HANDLED", "covered_route", "in_frame_route", "secure_routes"]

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
            out[fid] = (in_frame_route(node, remote, stream, decode), route[1])
        elif kind == "window":
            out[fid] = (covered_route(node, remote, spec, route[0]), route[1])
        elif kind == "none":
            out[fid] = (_plain(node, remote, route[0]), route[1])
        else:
            out.pop(fid, None)
    for fid in node._own_ids:
        out.pop(fid, None)
    return out


def in_frame_route(node: Any, remote: Remote, stream: RxStream, decode: Decoder) -> Decoder:
    """The accepting check of an in-frame stream with the contract's 8-bit FV
    (:meth:`RxStream.verify` written out: the calls around the CMAC cost more than the
    CMAC), then ``decode(msg)``: its value, the freshness value accepted and the frame
    counted OK; None with nothing changed when either refuses."""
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


def covered_route(node: Any, remote: Remote, spec: Any, decode: Decoder) -> Decoder:
    """A covered frame of a stream window: ``decode(msg)``'s value, the frame added to
    the window and counted PENDING; None with nothing changed when the window is full,
    its sender's trip unknown, or ``decode`` refuses."""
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
    def authenticator(msg: can.Message) -> Any:
        if msg.is_extended_id:
            return None
        node.authenticator_checked(remote, bytes(msg.data))
        return HANDLED

    return authenticator
