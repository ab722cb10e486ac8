"""One time base for a real-time recording: both directions on the wall clock.

A process on SocketCAN receives frames stamped by the kernel (``SO_TIMESTAMP``:
``CLOCK_REALTIME``, the base of ``time.time()``); the frames it builds itself carry the
loop's own time (seconds since the loop started). Written side by side, a trace would
hold two bases, and python-can's writers clamp a frame older than the previous one to
that one's time, so the send times of the process's own frames would be lost.
:class:`WallClockRecording` stands between a loop and its recorder: a frame the process
sent (``is_rx`` False) is written with the wall-clock time at which it was handed over,
right after ``bus.send`` returned (what the kernel's echo of it carries, within the
call's duration); a received frame keeps its receive stamp. candump records in the same
base, so the trace lines up with candump and with the journal.

Order. A frame that reached the socket while the process was computing (or while it
was behind) is read after the process has sent its commands, though its stamp is
earlier. So the process's own frames wait in a buffer and are merged by time with the
received ones: a received frame first writes the buffered frames stamped before it
(the socket is read in arrival order, so every frame stamped earlier has been read by
then); :meth:`flush` writes the rest. On a live bus (the sensors stream every period)
an own frame waits about one period; on a quiet bus at most ``hold_s`` (1 s), then it
is written when the next own frame comes. Those waiting frames are what a ``SIGKILL``
loses (none on the receive side). A received frame read more than ``hold_s`` late can
still land behind a newer own frame.

Lock-step runs keep their virtual time stamps (a deterministic trace); this is for the
real-time shells only. Standard library and python-can only.
"""

from __future__ import annotations

import copy
import time
from collections import deque
from collections.abc import Callable

import can

__all__ = ["WallClockRecording"]


class WallClockRecording(can.Listener):
    """Forward frames to ``recorder`` with the process's own frames on the wall clock.

    recorder : the trace writer (any :class:`can.Listener`); hold_s : the longest an own
    frame waits for earlier received frames; clock : the wall clock (``time.time``).
    Used from the loop's thread only.
    """

    def __init__(self, recorder: can.Listener, *, hold_s: float = 1.0,
                 clock: Callable[[], float] = time.time) -> None:
        self.recorder = recorder
        self.hold_s = hold_s
        self.clock = clock
        self._pending: deque[can.Message] = deque()

    def _write_until(self, t: float) -> None:
        while self._pending and self._pending[0].timestamp <= t:
            self.recorder.on_message_received(self._pending.popleft())

    def on_message_received(self, msg: can.Message) -> None:
        """Record ``msg``: restamped and buffered when it is the process's own frame."""
        if msg.is_rx:
            self._write_until(msg.timestamp)
            self.recorder.on_message_received(msg)
            return
        stamped = copy.copy(msg)   # the caller's frame keeps its loop time
        stamped.timestamp = self.clock()
        self._write_until(stamped.timestamp - self.hold_s)
        self._pending.append(stamped)

    def flush(self) -> None:
        """Write every buffered frame (before the recorder is closed)."""
        self._write_until(float("inf"))

    def stop(self) -> None:
        """Flush; the recorder itself is closed by its owner."""
        self.flush()
