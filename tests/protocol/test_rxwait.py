"""The real-time nodes' wait for a deadline: on time it blocks, late it reads what is
queued, bounded, in order; a bus error reaches the caller."""

from __future__ import annotations

from collections import deque

import can
import pytest

from can_protocol.rxwait import LATE_READS, receive_until


class QueueBus(can.BusABC):
    """Frames from a queue; ``recv(timeout)`` on an empty queue lets ``timeout`` pass on
    the simulated clock ``t``."""

    def __init__(self) -> None:
        super().__init__(channel="queue")
        self.queue: deque[can.Message] = deque()
        self.t = 0.0
        self.timeouts: list[float] = []

    def send(self, msg, timeout=None):
        pass

    def recv(self, timeout=None):
        self.timeouts.append(timeout)
        if self.queue:
            return self.queue.popleft()
        self.t += timeout or 0.0
        return None

    def _recv_internal(self, timeout):
        return None, False


def _frames(n: int) -> list[can.Message]:
    return [can.Message(arbitration_id=0x100 + (i % 0x80), data=i.to_bytes(2, "little"),
                        is_extended_id=False) for i in range(n)]


def _run(bus: QueueBus, deadline: float, **kw) -> tuple[int, list[int]]:
    seen: list[int] = []
    late = receive_until(bus, deadline, lambda: bus.t,
                         lambda m, now: seen.append(int.from_bytes(m.data, "little")), **kw)
    return late, seen


def test_on_time_it_waits_for_the_deadline_and_reads_on_the_way() -> None:
    bus = QueueBus()
    bus.queue.extend(_frames(3))
    late, seen = _run(bus, 0.01)
    bus.shutdown()
    assert seen == [0, 1, 2] and late == 0
    assert bus.t == pytest.approx(0.01)           # it slept until the deadline
    assert bus.timeouts[-1] == 0.0                # and looked once more, without waiting


def test_late_it_reads_the_queued_frames_in_order_without_waiting() -> None:
    bus = QueueBus()
    bus.t = 0.5                                   # 500 ms behind
    bus.queue.extend(_frames(5))
    late, seen = _run(bus, 0.0)
    bus.shutdown()
    assert seen == [0, 1, 2, 3, 4] and late == 5
    assert set(bus.timeouts) == {0.0} and bus.t == 0.5


def test_a_flood_is_read_in_bounded_slices_in_order() -> None:
    bus = QueueBus()
    bus.t = 1.0
    bus.queue.extend(_frames(3 * LATE_READS + 10))
    slices = [_run(bus, 0.0) for _ in range(4)]
    bus.shutdown()
    assert [late for late, _ in slices] == [LATE_READS] * 3 + [10]
    assert [i for _, seen in slices for i in seen] == list(range(3 * LATE_READS + 10))
    assert _run(QueueBus(), 0.0, late_reads=0) == (0, [])


def test_the_listener_sees_every_frame_before_the_handler() -> None:
    order: list[str] = []

    class Tap(can.Listener):
        def on_message_received(self, msg):
            order.append("rec")

    bus = QueueBus()
    bus.t = 1.0
    bus.queue.extend(_frames(2))
    receive_until(bus, 0.0, lambda: bus.t, lambda m, now: order.append("core"), listener=Tap())
    bus.shutdown()
    assert order == ["rec", "core", "rec", "core"]


def test_a_frame_from_another_process_on_this_host_is_recorded_as_received() -> None:
    """python-can's socketcan gives ``is_rx=False`` to every frame made on this host
    (the emulator on vcan, a console on the robot): read here, it was received."""
    from can_protocol.timebase import WallClockRecording

    written: list[can.Message] = []

    class Sink(can.Listener):
        def on_message_received(self, msg):
            written.append(msg)

    bus = QueueBus()
    bus.t = 1.0
    local = _frames(1)[0]
    local.is_rx, local.timestamp = False, 1797586450.25     # the kernel's receive stamp
    bus.queue.append(local)
    recording = WallClockRecording(Sink(), clock=lambda: 1797586999.0)
    receive_until(bus, 0.0, lambda: bus.t, lambda m, now: None, listener=recording)
    recording.flush()
    bus.shutdown()
    assert [(m.is_rx, m.timestamp) for m in written] == [(True, 1797586450.25)]


def test_a_bus_error_reaches_the_caller_after_the_frames_before_it() -> None:
    class FailingBus(QueueBus):
        def recv(self, timeout=None):
            if not self.queue:
                raise can.CanOperationError("Network is down")
            return super().recv(timeout)

    bus = FailingBus()
    bus.queue.extend(_frames(2))
    seen: list[int] = []
    with pytest.raises(can.CanOperationError):
        receive_until(bus, 0.0, lambda: 1.0,
                      lambda m, now: seen.append(int.from_bytes(m.data, "little")))
    bus.shutdown()
    assert seen == [0, 1]
