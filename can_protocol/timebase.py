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

Order, by knowledge rather than by waiting. A frame that reached the socket while the
process was computing (or while it was behind) is read after the process has sent its
commands, though its stamp is earlier. So the process's own frames wait in a buffer
and are written, merged by time, when it is known that no earlier received frame can
still come:

- a received frame writes the buffered frames stamped before it (the socket is read in
  arrival order, so every frame stamped earlier has been read by then);
- the real-time read (:func:`can_protocol.rxwait.receive_until`, both loops) tells the
  recording each time it found the socket's queue empty: :meth:`mark` is taken before
  the ``recv`` call, :meth:`drained` is called with it when the call returned nothing.
  Every frame read later was stamped after that mark, less the time between the
  kernel's stamp and the frame's arrival in the socket's queue (the stamp is taken when
  the network stack takes the frame, the softirq queues it), so the own frames stamped
  up to the watermark ``mark - guard`` are written. The guard is ``guard_s`` (20 ms) or
  twice the largest lag seen so far, whichever is larger: a received frame stamped
  before the last drained mark shows a lag of at least the difference, and the
  recording learns it (:attr:`lag_s`). It also covers a bus whose ``recv`` returns
  nothing while frames are queued (a reader that cannot tell "empty" from "skipped").

A loop however late empties its queue sooner or later (``receive_until`` reads what is
queued, bounded per tick); until then its own frames wait. Memory is bounded: past
``max_hold_s`` of wall time or ``max_frames`` waiting frames the oldest are written
anyway (counted in :attr:`forced`); a received frame that then arrives older than a
frame already written is written as it comes (counted in :attr:`out_of_order`). Both
counts are logged on :meth:`stop` by the owners (the controller's and the emulator's
shells). Waiting frames are what a ``SIGKILL`` loses (none on the receive side).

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

#: the least margin for the kernel's stamp-to-queue lag (python-can's virtual bus too:
#: stamp, then enqueue, and a thread switch between them)
GUARD_S = 20e-3


class WallClockRecording(can.Listener):
    """Forward frames to ``recorder`` with the process's own frames on the wall clock.

    recorder : the trace writer (any :class:`can.Listener`); max_hold_s / max_frames :
    the memory bound past which own frames are written without waiting for the queue to
    be drained (counted in ``forced``); guard_s : the least margin subtracted from a
    drained mark (the lag seen, doubled, when larger); clock :
    the wall clock (``time.time``). Used from the loop's thread only.
    """

    def __init__(self, recorder: can.Listener, *, max_hold_s: float = 10.0,
                 max_frames: int = 20_000, guard_s: float = GUARD_S,
                 clock: Callable[[], float] = time.time) -> None:
        self.recorder = recorder
        self.max_hold_s = max_hold_s
        self.max_frames = max_frames
        self.guard_s = guard_s
        self.clock = clock
        self._pending: deque[can.Message] = deque()
        self._last = float("-inf")     # stamp of the last frame written
        self._mark = float("-inf")     # the last drained mark
        self.lag_s = 0.0               # largest stamp-to-queue lag seen
        self.forced = 0                # own frames written past the memory bound
        self.out_of_order = 0          # frames written older than the one before

    def _write(self, msg: can.Message) -> None:
        if msg.timestamp < self._last:
            self.out_of_order += 1
        else:
            self._last = msg.timestamp
        self.recorder.on_message_received(msg)

    def _write_until(self, t: float) -> None:
        while self._pending and self._pending[0].timestamp <= t:
            self._write(self._pending.popleft())

    def on_message_received(self, msg: can.Message) -> None:
        """Record ``msg``: restamped and buffered when it is the process's own frame."""
        if msg.is_rx:
            if msg.timestamp < self._mark and self._mark - msg.timestamp > self.lag_s:
                self.lag_s = self._mark - msg.timestamp
            self._write_until(msg.timestamp)
            self._write(msg)
            return
        stamped = copy.copy(msg)   # the caller's frame keeps its loop time
        stamped.timestamp = self.clock()
        self._pending.append(stamped)
        pending = self._pending
        while pending and (len(pending) > self.max_frames
                           or stamped.timestamp - pending[0].timestamp > self.max_hold_s):
            self.forced += 1
            self._write(pending.popleft())

    def mark(self) -> float:
        """The wall-clock time before a ``recv`` call (for :meth:`drained`)."""
        return self.clock()

    def drained(self, mark: float) -> None:
        """The socket's queue was found empty by a ``recv`` started at ``mark``: every
        frame still to come is stamped after ``mark`` less the guard."""
        self._mark = mark
        guard = min(max(self.guard_s, 2.0 * self.lag_s), self.max_hold_s)
        self._write_until(mark - guard)

    @property
    def waiting(self) -> int:
        """Own frames buffered now."""
        return len(self._pending)

    def flush(self) -> None:
        """Write every buffered frame (before the recorder is closed)."""
        self._write_until(float("inf"))

    def summary(self) -> str:
        """One line for the log: how many frames broke the order and why."""
        return (f"recording: {self.forced} own frames written past the bound "
                f"({self.max_hold_s:g} s / {self.max_frames} frames), "
                f"{self.out_of_order} written out of order, stamp-to-queue lag up to "
                f"{self.lag_s * 1e3:.1f} ms")

    def stop(self) -> None:
        """Flush; the recorder itself is closed by its owner."""
        self.flush()
