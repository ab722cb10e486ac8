"""The lock-step shell's waits: a long one for the bench's first frame, a short one after."""

from __future__ import annotations

import can
import pytest

from firmware_py.runtime import lockstep


class FakeClock:
    def __init__(self) -> None:
        self.t = 50.0

    def __call__(self) -> float:
        return self.t


class ScriptedBus(can.BusABC):
    """recv(timeout) moves the fake clock; returns a (non-step) frame at the given times."""

    def __init__(self, clock: FakeClock, frames_at: list[float]) -> None:
        super().__init__(channel="scripted")
        self.clock, self.frames_at = clock, sorted(frames_at)
        self.sent: list[can.Message] = []

    def send(self, msg, timeout=None):
        self.sent.append(msg)

    def recv(self, timeout=None):
        if self.frames_at and self.frames_at[0] <= self.clock.t + (timeout or 0.0):
            self.clock.t = max(self.clock.t, self.frames_at.pop(0))
            return can.Message(arbitration_id=0x7FF, data=b"", is_extended_id=False)
        self.clock.t += timeout or 0.0
        return None

    def _recv_internal(self, timeout):
        return None, False


class IdleCore:
    def step_of(self, msg):
        return None

    def hello_frames(self, t):
        return []


@pytest.fixture
def clock(monkeypatch: pytest.MonkeyPatch) -> FakeClock:
    c = FakeClock()
    monkeypatch.setattr(lockstep.time, "monotonic", c)
    return c


def test_before_the_first_frame_the_wait_is_the_startup_timeout(clock: FakeClock) -> None:
    t0 = clock.t
    steps = lockstep.run_lockstep(IdleCore(), ScriptedBus(clock, []), idle_timeout_s=2.0,
                                  startup_timeout_s=30.0)
    assert steps == 0
    assert 30.0 < clock.t - t0 <= 31.0


def test_after_a_frame_the_wait_is_the_idle_timeout(clock: FakeClock) -> None:
    t0 = clock.t
    # the bench starts 20 s late (compiling), sends one frame, then goes quiet
    lockstep.run_lockstep(IdleCore(), ScriptedBus(clock, [t0 + 20.0]), idle_timeout_s=2.0,
                          startup_timeout_s=30.0)
    assert 22.0 < clock.t - t0 <= 23.0


def test_no_startup_timeout_falls_back_to_waiting_forever_until_stopped(clock: FakeClock) -> None:
    import threading

    stop = threading.Event()

    class StoppingBus(ScriptedBus):
        def recv(self, timeout=None):
            if clock.t > 1000.0:
                stop.set()
            return super().recv(timeout)

    lockstep.run_lockstep(IdleCore(), StoppingBus(clock, []), idle_timeout_s=2.0,
                          startup_timeout_s=None, stop=stop)
    assert clock.t > 1000.0


def test_a_long_idle_timeout_is_not_shortened_by_the_startup_timeout(clock: FakeClock) -> None:
    t0 = clock.t
    lockstep.run_lockstep(IdleCore(), ScriptedBus(clock, []), idle_timeout_s=300.0,
                          startup_timeout_s=60.0)
    assert 300.0 < clock.t - t0 <= 301.0
