"""The controller's lock-step shell: feed_all is feed frame by frame."""

from __future__ import annotations

import can
import pytest

from firmware_py.runtime.lockstep import LockstepServer

STEP_ID = 0x7F


class _Core:
    """Records what the shell hands it; a step frame's payload byte 0 is its index."""

    def __init__(self, with_step_id: bool) -> None:
        self.calls: list[tuple] = []
        if with_step_id:
            self.step_frame_id = STEP_ID

    def step_of(self, msg: can.Message):
        if msg.arbitration_id != STEP_ID or msg.data[0] == 0xFF:   # 0xFF: a bad step frame
            return None
        return msg.data[0], msg.data[0] * 0.002

    def handle(self, msg: can.Message, now: float) -> None:
        self.calls.append(("handle", msg.arbitration_id, bytes(msg.data), now))

    def tick(self, now: float) -> list[can.Message]:
        self.calls.append(("tick", now))
        return [can.Message(arbitration_id=0x40, data=[int(now * 500)]),
                can.Message(arbitration_id=0x41, data=[int(now * 500)])]


def _frames() -> list[can.Message]:
    out = []
    for k in range(4):
        out += [can.Message(arbitration_id=0x10 + k, data=[k]),
                can.Message(arbitration_id=STEP_ID, data=[0xFF]),
                can.Message(arbitration_id=0x20, data=[k, 1])]
        if k != 2:
            out.append(can.Message(arbitration_id=STEP_ID, data=[k]))
    return out


@pytest.mark.parametrize("with_step_id", [True, False])
def test_feed_all_is_feed_frame_by_frame(with_step_id: bool) -> None:
    one, many = _Core(with_step_id), _Core(with_step_id)
    s_one, s_many = LockstepServer(one), LockstepServer(many)
    frames = _frames()
    sent_one = []
    for m in frames:
        out = s_one.feed(m)
        if out:
            sent_one += out
    sent_many = s_many.feed_all(frames[:5]) + s_many.feed_all(frames[5:])
    assert one.calls == many.calls and len(one.calls) > 10
    assert [(m.arbitration_id, bytes(m.data)) for m in sent_many] == \
        [(m.arbitration_id, bytes(m.data)) for m in sent_one]
    assert (s_many.steps, s_many.t_k) == (s_one.steps, s_one.t_k) == (3, 0.006)
    assert s_many.feed_all([]) == []


@pytest.mark.parametrize("restamp", [False, True])
def test_restamp_gives_a_steps_frames_its_virtual_time(restamp: bool) -> None:
    # frames of three steps that a fast bench delivered 0.1 ms apart on the wall clock
    seen: list[float] = []

    class Core(_Core):
        def handle(self, msg: can.Message, now: float) -> None:
            seen.append(msg.timestamp)

    server = LockstepServer(Core(with_step_id=True), restamp=restamp)
    wall = 1_700_000_000.0
    for k in (1, 2, 3):
        for m in (can.Message(arbitration_id=0x10, data=[k], timestamp=wall),
                  can.Message(arbitration_id=STEP_ID, data=[k], timestamp=wall + 5e-5)):
            server.feed(m)
        wall += 1e-4
    if restamp:
        assert seen == [0.002, 0.002, 0.004, 0.004, 0.006, 0.006]   # t_k of each step
    else:
        assert seen[2] - seen[0] == pytest.approx(1e-4, abs=1e-6)  # the wall clock's pace


def test_the_lockstep_process_restamps() -> None:
    # run_lockstep serves a bus whose stamps are the receiver's wall clock (vcan,
    # udp_multicast): an ODrive duplicate-node check on those stamps faulted at arming
    from collections import deque

    from firmware_py.runtime.lockstep import run_lockstep

    seen: list[float] = []

    class Core(_Core):
        def handle(self, msg: can.Message, now: float) -> None:
            seen.append(msg.timestamp)

        def hello_frames(self, now: float) -> list[can.Message]:
            return []

    class Bus(can.BusABC):
        def __init__(self) -> None:
            super().__init__(channel="wall")
            self.queue = deque(can.Message(arbitration_id=i, data=[k], timestamp=1e9 + k * 1e-4)
                               for k in (1, 2) for i in (0x10, STEP_ID))

        def send(self, msg, timeout=None) -> None:
            pass

        def _recv_internal(self, timeout):
            return (self.queue.popleft() if self.queue else None), False

    bus = Bus()
    assert run_lockstep(Core(with_step_id=True), bus, max_steps=2, idle_timeout_s=0.1) == 2
    bus.shutdown()
    assert seen == [0.002, 0.002, 0.004, 0.004]
