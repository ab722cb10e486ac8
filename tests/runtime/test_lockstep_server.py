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
