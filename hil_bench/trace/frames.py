"""A CAN trace held as columns: one numpy array per frame field.

A ten-minute 500 Hz run is a few million frames; as :class:`can.Message` objects it
would take gigabytes, as columns a few tens of megabytes, and summary, decoding and
plotting become array operations.  :meth:`Trace.message` builds a
:class:`can.Message` for one frame when a consumer (replay) needs one.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field

import can
import numpy as np

from can_protocol.tracefile import printable

__all__ = ["Trace", "ParseIssue", "FrameColumns", "DIR_RX", "DIR_TX", "DIR_UNKNOWN"]

#: Values of :attr:`Trace.direction`.
DIR_RX, DIR_TX, DIR_UNKNOWN = 1, 0, -1

#: Bits of :attr:`Trace.flags`.
FLAG_EXTENDED, FLAG_REMOTE, FLAG_ERROR, FLAG_FD, FLAG_BRS, FLAG_ESI = 1, 2, 4, 8, 16, 32


@dataclass(frozen=True)
class ParseIssue:
    """A line of a trace file that could not be read (the rest still is).

    Attributes
    ----------
    line : int
        1-based line number in the file (0 when the format has no lines, e.g. BLF).
    reason : str
        Short machine-readable cause, e.g. ``"truncated"``, ``"bad_hex"``, ``"dlc"``.
    text : str
        The offending line (shortened to 120 characters).
    """

    line: int
    reason: str
    text: str

    def __str__(self) -> str:
        # the text of a binary file is not echoed raw: escaped, ASCII only
        return f"line {self.line}: {self.reason}: {printable(self.text, 120)}"


class FrameColumns:
    """Growable per-field lists that :meth:`freeze` turns into a :class:`Trace`."""

    def __init__(self) -> None:
        self.t: list[float] = []
        self.arbitration_id: list[int] = []
        self.flags: list[int] = []
        self.direction: list[int] = []
        self.dlc: list[int] = []
        self.data: list[bytes] = []
        self.channel: list[int] = []
        self._channels: dict[str, int] = {}

    def channel_index(self, name: str) -> int:
        index = self._channels.get(name)
        if index is None:
            index = self._channels[name] = len(self._channels)
        return index

    def append(self, t: float, arbitration_id: int, flags: int, direction: int, dlc: int,
               data: bytes, channel: str) -> None:
        self.t.append(t)
        self.arbitration_id.append(arbitration_id)
        self.flags.append(flags)
        self.direction.append(direction)
        self.dlc.append(dlc)
        self.data.append(data)
        self.channel.append(self.channel_index(channel))

    def append_message(self, msg: can.Message, default_channel: str = "") -> None:
        flags = ((FLAG_EXTENDED if msg.is_extended_id else 0)
                 | (FLAG_REMOTE if msg.is_remote_frame else 0)
                 | (FLAG_ERROR if msg.is_error_frame else 0)
                 | (FLAG_FD if msg.is_fd else 0)
                 | (FLAG_BRS if msg.bitrate_switch else 0)
                 | (FLAG_ESI if msg.error_state_indicator else 0))
        channel = default_channel if msg.channel is None else str(msg.channel)
        self.append(float(msg.timestamp), int(msg.arbitration_id), flags,
                    DIR_RX if msg.is_rx else DIR_TX, int(msg.dlc), bytes(msg.data), channel)

    def freeze(self, *, source: str = "", fmt: str = "", has_timestamps: bool = True,
               issues: Iterable[ParseIssue] = ()) -> Trace:
        n = len(self.t)
        width = max((len(d) for d in self.data), default=0)
        width = max(8, width)
        data = np.zeros((n, width), dtype=np.uint8)
        if n:
            joined = b"".join(d.ljust(width, b"\0") for d in self.data)
            data[:] = np.frombuffer(joined, dtype=np.uint8).reshape(n, width)
        return Trace(
            t=np.asarray(self.t, dtype=np.float64),
            arbitration_id=np.asarray(self.arbitration_id, dtype=np.uint32),
            flags=np.asarray(self.flags, dtype=np.uint8),
            direction=np.asarray(self.direction, dtype=np.int8),
            dlc=np.asarray(self.dlc, dtype=np.uint8),
            length=np.asarray([len(d) for d in self.data], dtype=np.uint8),
            data=data,
            channel=np.asarray(self.channel, dtype=np.uint16),
            channels=tuple(self._channels),
            source=source,
            format=fmt,
            has_timestamps=has_timestamps,
            issues=tuple(issues),
        )


@dataclass(frozen=True, eq=False)
class Trace:
    """The frames of one trace file as arrays of length N (N frames).

    Attributes
    ----------
    t : (N,) float64
        Timestamps [s] as written in the file (NaN when the file has none).
    arbitration_id : (N,) uint32
    flags : (N,) uint8
        OR of ``FLAG_EXTENDED``, ``FLAG_REMOTE``, ``FLAG_ERROR``, ``FLAG_FD``, ...
    direction : (N,) int8
        ``DIR_RX`` (1), ``DIR_TX`` (0) or ``DIR_UNKNOWN`` (-1, the file does not say).
    dlc, length : (N,) uint8
        Data length code and the number of payload bytes stored.
    data : (N, W) uint8
        Payload, zero padded to W >= 8 bytes.
    channel : (N,) uint16
        Index into :attr:`channels`.
    issues : tuple of ParseIssue
        Lines that could not be read.
    """

    t: np.ndarray
    arbitration_id: np.ndarray
    flags: np.ndarray
    direction: np.ndarray
    dlc: np.ndarray
    length: np.ndarray
    data: np.ndarray
    channel: np.ndarray
    channels: tuple[str, ...] = ()
    source: str = ""
    format: str = ""
    has_timestamps: bool = True
    issues: tuple[ParseIssue, ...] = field(default_factory=tuple)

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def is_error(self) -> np.ndarray:
        """(N,) bool: error frames."""
        return (self.flags & FLAG_ERROR) != 0

    def payload(self, i: int) -> bytes:
        """The payload bytes of frame ``i``."""
        return self.data[i, : self.length[i]].tobytes()

    def message(self, i: int) -> can.Message:
        """Frame ``i`` as a :class:`can.Message` (timestamp, channel, direction kept)."""
        flags = int(self.flags[i])
        direction = int(self.direction[i])
        return can.Message(
            timestamp=float(self.t[i]),
            arbitration_id=int(self.arbitration_id[i]),
            is_extended_id=bool(flags & FLAG_EXTENDED),
            is_remote_frame=bool(flags & FLAG_REMOTE),
            is_error_frame=bool(flags & FLAG_ERROR),
            is_fd=bool(flags & FLAG_FD),
            bitrate_switch=bool(flags & FLAG_BRS),
            error_state_indicator=bool(flags & FLAG_ESI),
            is_rx=direction != DIR_TX,
            dlc=int(self.dlc[i]),
            data=self.payload(i),
            channel=self.channels[int(self.channel[i])] if self.channels else None,
            check=False,
        )

    def message_factory(self) -> tuple[Callable[[int], can.Message], Callable[[int], bytes]]:
        """Fast ``(message(i), payload(i))`` for loops over many frames.

        Same results as :meth:`message` and :meth:`payload`, from Python lists made
        once, instead of numpy scalar indexing per field.
        """
        raw = self.data.tobytes()
        width = self.data.shape[1] if self.data.ndim == 2 else 8
        ts, arbs, flags = self.t.tolist(), self.arbitration_id.tolist(), self.flags.tolist()
        dirs, dlcs, lengths = self.direction.tolist(), self.dlc.tolist(), self.length.tolist()
        names = [self.channels[c] for c in self.channel.tolist()] if self.channels else None
        message_class = can.Message

        def payload(i: int) -> bytes:
            start = i * width
            return raw[start:start + lengths[i]]

        def message(i: int) -> can.Message:
            f = flags[i]
            start = i * width
            return message_class(
                timestamp=ts[i], arbitration_id=arbs[i], is_extended_id=bool(f & FLAG_EXTENDED),
                is_remote_frame=bool(f & FLAG_REMOTE), is_error_frame=bool(f & FLAG_ERROR),
                is_fd=bool(f & FLAG_FD), bitrate_switch=bool(f & FLAG_BRS),
                error_state_indicator=bool(f & FLAG_ESI), is_rx=dirs[i] != DIR_TX, dlc=dlcs[i],
                data=raw[start:start + lengths[i]], channel=names[i] if names else None,
                check=False)

        return message, payload

    def messages(self) -> Iterator[can.Message]:
        """All frames as :class:`can.Message`, in file order."""
        for i in range(len(self)):
            yield self.message(i)

    @classmethod
    def from_messages(cls, messages: Iterable[can.Message], *, source: str = "",
                      fmt: str = "messages") -> Trace:
        """Columns from python-can messages (e.g. a recording held in memory)."""
        columns = FrameColumns()
        for msg in messages:
            columns.append_message(msg)
        return columns.freeze(source=source, fmt=fmt)
