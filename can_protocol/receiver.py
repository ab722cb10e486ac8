"""Receive path: validate any incoming frame and return its typed value, or reject it.

Checks, in order: frame format (data frame, 11-bit id; FD frames only when
``config.fd``), known id under the
:class:`~can_protocol.ids.BusConfig`, DLC, CRC (E2E profile 2 layout), alive counter
(repeat, jump beyond ``max_delta``, wrap 15 -> 0), range / value table and finiteness
after scaling. A rejection raises :class:`~can_protocol.errors.FrameRejected` with a
:class:`~can_protocol.errors.RejectReason` and is counted per reason.

>>> from can_protocol.sender import Sender
>>> cfg = BusConfig()
>>> tx, rx = Sender(cfg, own_node=cfg.bench), Receiver(cfg)
>>> rx.decode(tx.encoder(cfg.motors[0], 0.5, -1.0))
Encoder(node=2, counter=0, angle_rad=0.5, velocity_rad_s=-1.0)
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import can

from can_protocol.codecs import CODECS
from can_protocol.dispatch import Handler
from can_protocol.errors import FrameRejected, RejectReason
from can_protocol.frames import FRAME_TYPES, Frame
from can_protocol.ids import BusConfig, id_table

__all__ = ["Receiver", "Route"]

#: A route of :meth:`Receiver.routes`: the stream's accepting decoder, the handler.
Route = tuple[Callable[[can.Message], Any], Handler | None]

_RANGE_REASONS = (RejectReason.OUT_OF_RANGE, RejectReason.NOT_FINITE)
# Stream state (a list, so the hot path uses specialised list subscripts): function,
# node, the generated decoder, the DBC's DLC, the last accepted counter (_NONE: no
# frame yet), the count of accepted frames.
_FUNCTION, _NODE, _DECODE, _DLC, _LAST, _COUNT = range(6)
_NONE = 16
# the generated stream decoders (codegen) keep the counter in st[4], the count in st[5]
assert (_LAST, _COUNT) == (4, 5)


def _acceptance(max_delta: int) -> list[tuple[bool, ...]]:
    """``table[last][counter]``: whether a counter step ``(counter - last) mod 16`` is
    accepted (1..max_delta); row ``_NONE`` (no frame yet) accepts every counter."""
    rows = [tuple(0 < (c - last) & 0x0F <= max_delta for c in range(16)) for last in range(16)]
    return [*rows, (True,) * 16]


class Receiver:
    """Stateful validator of one node's received frames (one alive counter per stream).

    Parameters
    ----------
    config : node ids and identifier layout.
    max_delta : largest accepted counter step (mod 16); default ``config.counter_max_delta``.
    """

    def __init__(self, config: BusConfig, max_delta: int | None = None) -> None:
        self.config = config
        self._streams: dict[int, list[Any]] = {
            fid: [function, node, CODECS[function].decode, CODECS[function].dlc, _NONE, 0]
            for function, node, fid in id_table(config)
        }
        self._fd = config.fd
        self._rejections = dict.fromkeys(RejectReason, 0)
        # the acceptance table, changed in place by the max_delta setter: the stream
        # decoders below (and every caller holding one) read the same list
        self._accept: list[tuple[bool, ...]] = []
        self.max_delta = config.counter_max_delta if max_delta is None else max_delta
        # per id the stream's accepting decoder (codegen's stream_decoder), on the
        # stream's state list and the acceptance table
        self._fast = {fid: CODECS[stream[_FUNCTION]].stream_decoder(stream[_NODE], stream,
                                                                     self._accept, self._fd)
                      for fid, stream in self._streams.items()}

    @property
    def max_delta(self) -> int:
        """Largest accepted counter step (mod 16), 1..14."""
        return self._max_delta

    @max_delta.setter
    def max_delta(self, value: int) -> None:
        if not 1 <= value <= 14:
            raise ValueError(f"max_delta must be in 1..14, got {value!r}")
        self._max_delta = value
        self._accept[:] = _acceptance(value)

    @property
    def accepted(self) -> int:
        """Frames accepted since construction, over all streams."""
        return sum(stream[_COUNT] for stream in self._streams.values())

    def routes(self, handler_for: Callable[[type], Handler | None]) -> dict[int, Route]:
        """Per id of the contract: its stream's accepting decoder and the handler of its
        frame type (``handler_for``, e.g. :meth:`Dispatcher.handler_for`; None: dropped).

        ``decoder(msg)`` is :meth:`decode`'s first step: the frame's value when it is a
        classic data frame that passes every check, counter included (the stream's state
        updated, the frame counted as accepted), else None with nothing changed, and the
        frame then belongs to :meth:`decode`, which finds and counts the rejection. For a
        receive path that looks the frame's id up once for both (no type dispatch).
        """
        return {fid: (self._fast[fid], handler_for(FRAME_TYPES[stream[_FUNCTION]]))
                for fid, stream in self._streams.items()}

    def secured_route_decoder(self, fid: int, size: int) -> Callable[[can.Message], Any]:
        """The accepting decoder of stream ``fid`` (as in :meth:`routes`) for its secured
        frames of ``size`` data bytes, the payload in front of the authentication trailer
        (read in place; the trailer is the caller's). Same stream state as :meth:`routes`'
        decoder: a frame accepted by either advances the counter for both."""
        stream = self._streams[fid]
        return CODECS[stream[_FUNCTION]].secured_decoder(stream[_NODE], stream, self._accept,
                                                         self._fd, size)

    @property
    def rejections(self) -> dict[RejectReason, int]:
        """Rejected frames per reason since construction (a copy)."""
        return dict(self._rejections)

    def reset(self, arbitration_id: int | None = None) -> None:
        """Forget the counter state of one stream (or all): its next frame is accepted
        whatever its counter (e.g. after the stream went stale)."""
        if arbitration_id is None:
            for stream in self._streams.values():
                stream[_LAST] = _NONE
        elif arbitration_id in self._streams:
            self._streams[arbitration_id][_LAST] = _NONE

    def _reject(self, reason: RejectReason, fid: int, detail: str, function: Any = None,
                node: int | None = None) -> FrameRejected:
        self._rejections[reason] += 1
        return FrameRejected(reason, fid, detail, function, node)

    def _dlc_mismatch(self, fid: int, stream: list[Any], msg: can.Message) -> FrameRejected:
        return self._reject(RejectReason.DLC, fid, f"dlc {msg.dlc} != {len(msg.data)} data bytes",
                            stream[_FUNCTION], stream[_NODE])

    def _counter(self, fid: int, stream: list[Any], counter: int) -> None:
        last, function, node = stream[_LAST], stream[_FUNCTION], stream[_NODE]
        if last != _NONE:
            step = (counter - last) & 0x0F
            if step == 0:
                raise self._reject(RejectReason.COUNTER_REPEAT, fid, f"counter {counter} repeated",
                                   function, node)
            if step > self._max_delta:
                stream[_LAST] = counter  # resynchronise on the new sequence
                raise self._reject(RejectReason.COUNTER_JUMP, fid,
                                   f"counter {last} -> {counter}", function, node)
        stream[_LAST] = counter

    def decode(self, msg: can.Message) -> Frame:
        """Validate and decode one received frame.

        Returns the frame's ``NamedTuple`` (see ``can_protocol.frames``); raises
        :class:`FrameRejected` (and nothing else) for any frame that fails a check.
        """
        # a classic data frame of a known id that passes every check is taken by its
        # stream's decoder in one call; anything else (None) takes the full path, which
        # finds and counts the rejection
        fast = self._fast.get(msg.arbitration_id)
        if fast is not None:
            value = fast(msg)
            if value is not None:
                return value
        return self._decode(msg)

    def _decode(self, msg: can.Message) -> Frame:
        fid = msg.arbitration_id
        if (msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame
                or (msg.is_fd and not self._fd)):
            raise self._reject(RejectReason.FRAME_FORMAT, fid, "not a classic 11-bit data frame")
        try:
            stream = self._streams[fid]
        except KeyError:
            raise self._reject(RejectReason.UNKNOWN_ID, fid, "not in the contract") from None
        data = msg.data
        # msg.dlc == the DBC's DLC == len(data) (the decoder checks the last): two int
        # compares instead of len() on the hot path; a mismatch of msg.dlc and the data
        # is reported as such, whichever check finds it.
        if msg.dlc != stream[_DLC] and msg.dlc != len(data):
            raise self._dlc_mismatch(fid, stream, msg)
        try:
            value = stream[_DECODE](stream[_NODE], data)
        except FrameRejected as exc:
            if exc.reason is RejectReason.DLC and msg.dlc != len(data):
                raise self._dlc_mismatch(fid, stream, msg) from None
            if exc.reason in _RANGE_REASONS:
                # The CRC held, so the counter is genuine: a repeat/jump is reported first.
                self._counter(fid, stream, data[1] & 0x0F)
            self._rejections[exc.reason] += 1
            raise FrameRejected(exc.reason, fid, exc.detail, stream[_FUNCTION],
                                stream[_NODE]) from None
        counter = value[1]
        if not self._accept[stream[_LAST]][counter]:
            self._counter(fid, stream, counter)  # raises the repeat / jump
        stream[_LAST] = counter
        stream[_COUNT] += 1
        return value
