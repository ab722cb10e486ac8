"""A real-time recording is written in time order, by knowledge of a drained queue:
a fake wall clock and a fake bus, a loop that falls seconds behind, the memory bound."""

from __future__ import annotations

import random
from collections import deque

import can
import pytest

from can_protocol.rxwait import receive_until
from can_protocol.timebase import WallClockRecording


class Sink(can.Listener):
    def __init__(self) -> None:
        self.written: list[can.Message] = []

    def on_message_received(self, msg: can.Message) -> None:
        self.written.append(msg)


class WallBus(can.BusABC):
    """Frames that arrive at given wall-clock times, stamped with them (as the kernel
    stamps a frame); ``recv`` lets the fake clock ``w`` run until a frame arrives or the
    timeout passes, and a frame read costs ``read_s`` (a slow computer)."""

    def __init__(self, arrivals: list[float], read_s: float = 0.0) -> None:
        super().__init__(channel="wall")
        self.read_s = read_s
        self.arrivals = deque(sorted(arrivals))
        self.w = arrivals[0] if arrivals else 0.0

    def send(self, msg, timeout=None):
        pass

    def recv(self, timeout=None):
        nxt = self.arrivals[0] if self.arrivals else float("inf")
        if nxt > self.w + (timeout or 0.0):
            self.w += timeout or 0.0
            return None
        self.w = max(self.w, nxt) + self.read_s
        self.arrivals.popleft()
        return can.Message(timestamp=nxt, arbitration_id=0x10, is_rx=False)

    def _recv_internal(self, timeout):
        return None, False


def _run_late_loop(seed: int, *, late_reads: int,
                   max_hold_s: float = 10.0) -> tuple[WallClockRecording, Sink, int]:
    """A 500 Hz loop against a 1 kHz sensor stream for 8 s of wall time, 0.3 ms per
    frame read, whose ticks now and then take 3 s (a stalled guest), so that it reads
    frames seconds after they were stamped and after it sent its own frames."""
    rng = random.Random(seed)
    t0 = 1_797_586_000.0
    bus = WallBus([t0 + 1e-3 * i for i in range(8000)], read_s=3e-4)
    sink = Sink()
    rec = WallClockRecording(sink, guard_s=0.0, max_hold_s=max_hold_s, clock=lambda: bus.w)
    period, k, own = 2e-3, 0, 0
    lag = 0.0
    while bus.arrivals or bus.w < t0 + 8.5:     # until every frame is read
        deadline = t0 + k * period

        def handle(msg: can.Message, now: float) -> None:
            nonlocal lag
            lag = max(lag, now - msg.timestamp)

        receive_until(bus, deadline, lambda: bus.w, handle, listener=rec,
                      late_reads=late_reads)
        stall = rng.random()
        bus.w += 3.0 if stall < 0.002 else rng.uniform(1e-4, 4e-3)   # compute
        for _ in range(2):
            rec.on_message_received(can.Message(timestamp=k * period, arbitration_id=0x41,
                                                is_rx=False))
            own += 1
        k = max(k + 1, int((bus.w - t0) / period) + 1)
    rec.flush()
    assert lag > 1.5, lag     # frames were read more than 1.5 s after their stamp
    return rec, sink, own


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("late_reads", [64, 4])
def test_a_loop_seconds_behind_writes_its_recording_in_time_order(seed, late_reads) -> None:
    rec, sink, own = _run_late_loop(seed, late_reads=late_reads)
    stamps = [m.timestamp for m in sink.written]
    received = [m for m in sink.written if m.is_rx]
    assert len(received) == 8000 and len(sink.written) == 8000 + own
    assert all(b >= a for a, b in zip(stamps, stamps[1:], strict=False))
    assert rec.out_of_order == 0 and rec.forced == 0 and rec.waiting == 0


def test_with_the_bound_at_1_s_the_stalls_are_written_anyway_and_counted() -> None:
    """The same late loop bounded at 1 s (the former fixed hold): its 3 s stalls
    overflow the bound; those frames are written anyway, counted, the received frames
    behind them counted out of order, and nothing is lost."""
    rec, sink, own = _run_late_loop(1, late_reads=4, max_hold_s=1.0)
    assert rec.forced > 0 and rec.out_of_order > 0
    assert len(sink.written) == 8000 + own and rec.waiting == 0


def test_drained_writes_the_own_frames_up_to_the_watermark_only() -> None:
    sink = Sink()
    now = [100.0]
    rec = WallClockRecording(sink, guard_s=2e-3, clock=lambda: now[0])
    for t in (100.000, 100.001, 100.004):
        now[0] = t
        rec.on_message_received(can.Message(timestamp=0.0, arbitration_id=0x41, is_rx=False))
    rec.drained(100.0035)                 # watermark 100.0015
    assert [m.timestamp for m in sink.written] == [100.000, 100.001]
    rec.on_message_received(can.Message(timestamp=100.002, arbitration_id=0x10))
    assert [m.timestamp for m in sink.written] == [100.000, 100.001, 100.002]
    assert rec.waiting == 1
    rec.stop()
    assert [m.timestamp for m in sink.written][-1] == 100.004 and rec.waiting == 0
    assert rec.forced == 0 and rec.out_of_order == 0


def test_the_memory_bound_is_respected_and_counted() -> None:
    sink = Sink()
    now = [0.0]
    rec = WallClockRecording(sink, max_frames=5, max_hold_s=2.5, clock=lambda: now[0])
    for i in range(8):                    # never drained: a queue that never empties
        now[0] = 1000.0 + 0.01 * i
        rec.on_message_received(can.Message(arbitration_id=0x41, is_rx=False))
        assert rec.waiting <= 5
    assert rec.forced == 3 and len(sink.written) == 3
    for i in range(5):                    # 1 s apart: at most 2.5 s of frames wait
        now[0] = 1001.0 + i
        rec.on_message_received(can.Message(arbitration_id=0x41, is_rx=False))
        waiting = [m.timestamp for m in rec._pending]
        assert waiting[-1] - waiting[0] <= 2.5
    forced = rec.forced
    assert forced > 3
    # a received frame older than what was written past the bound: written, counted
    rec.on_message_received(can.Message(timestamp=1000.5, arbitration_id=0x10))
    assert rec.out_of_order == 1
    rec.flush()
    assert len(sink.written) == 8 + 5 + 1 and rec.waiting == 0
    assert "out of order" in rec.summary() and str(forced) in rec.summary()


def test_receive_until_marks_before_the_recv_that_found_the_queue_empty() -> None:
    marks: list[float] = []
    bus = WallBus([10.0, 10.001])

    class Probe(can.Listener):
        def on_message_received(self, msg):
            pass

        def mark(self) -> float:
            return bus.w

        def drained(self, mark: float) -> None:
            marks.append(mark)

    bus.w = 9.9995
    receive_until(bus, 10.004, lambda: bus.w, lambda m, now: None, listener=Probe())
    # the two frames are read, then a recv from 10.001 waits to the deadline and
    # returns nothing, then the on-time check finds it empty again
    assert marks[0] == pytest.approx(10.001)
    assert all(m >= 10.001 for m in marks)


def test_on_a_quiet_bus_the_own_frames_are_written_at_the_next_wait() -> None:
    """No received frame to merge with: the empty queue alone releases them, so nothing
    waits past the next tick's wait (with a 2 ms guard, one 500 Hz period; the former
    fixed hold kept them 1 s)."""
    bus = WallBus([])
    bus.w = 500.0
    sink = Sink()
    rec = WallClockRecording(sink, guard_s=2e-3, clock=lambda: bus.w)
    for k in range(1, 50):
        rec.on_message_received(can.Message(arbitration_id=0x41, is_rx=False))
        bus.w += 1e-4
        receive_until(bus, 500.0 + k * 2e-3, lambda: bus.w, lambda m, now: None, listener=rec)
        assert rec.waiting <= 1
    rec.flush()
    assert len(sink.written) == 49 and rec.forced == 0


def test_a_frame_queued_late_after_its_stamp_widens_the_guard() -> None:
    """A frame stamped 5 ms before a drained mark, read after it: it reached the queue at
    least 5 ms after its stamp, so the next own frames wait for twice that."""
    sink = Sink()
    now = [200.0]
    rec = WallClockRecording(sink, guard_s=1e-3, clock=lambda: now[0])
    rec.drained(200.010)
    rec.on_message_received(can.Message(timestamp=200.005, arbitration_id=0x10))
    assert rec.lag_s == pytest.approx(0.005)
    now[0] = 200.011
    rec.on_message_received(can.Message(arbitration_id=0x41, is_rx=False))
    rec.drained(200.020)              # 200.011 > 200.020 - 2 x 5 ms: still waits
    assert rec.waiting == 1
    rec.drained(200.0215)
    assert rec.waiting == 0 and rec.out_of_order == 0
    assert "lag up to 5.0 ms" in rec.summary()
