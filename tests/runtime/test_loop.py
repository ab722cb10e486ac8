"""The fixed-rate loop on a simulated clock: absolute deadlines, overruns, skipped periods."""

from __future__ import annotations

import time
from collections import deque

import can
import pytest

import can_protocol as cp
from can_protocol.rxwait import LATE_READS
from firmware_py.runtime.loop import run_realtime


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


class SleepBus(can.BusABC):
    """recv(timeout) just lets the simulated time pass."""

    def __init__(self, clock: FakeClock) -> None:
        super().__init__(channel="sleep")
        self.clock = clock

    def send(self, msg, timeout=None):
        pass

    def recv(self, timeout=None):
        # python-can's recv loops on the real clock; this one only moves the simulated one
        self.clock.t += timeout or 0.0
        return None

    def _recv_internal(self, timeout):
        return None, False


class StubCore:
    """Ticks take ``compute(k)`` seconds of simulated time."""

    state = "ready"

    def __init__(self, clock: FakeClock, compute) -> None:
        self.clock, self.compute = clock, compute
        self.ticks: list[float] = []
        self.overruns = 0
        self.loop = None
        self.pauses: list[tuple[float, float, int]] = []

    def handle(self, msg, now):
        pass

    def tick(self, now):
        self.ticks.append(now)
        self.clock.t += self.compute(len(self.ticks))
        return []

    def report_bus_error(self, kind, now):
        raise AssertionError(kind)

    def report_overrun(self, overran):
        self.overruns += overran

    def report_pause(self, length_s, now):
        self.pauses.append((now, length_s, len(self.ticks)))

    def report_loop(self, stats):
        self.loop = stats


def _run(compute, duration=0.2, period=0.002):
    clock = FakeClock()
    core = StubCore(clock, compute)
    bus = SleepBus(clock)
    stats = run_realtime(core, bus, period, duration_s=duration, clock=clock)
    bus.shutdown()
    return core, stats


def test_deadlines_are_absolute_and_do_not_drift() -> None:
    core, stats = _run(lambda k: 0.0013)          # 65 % of the period every time
    assert len(core.ticks) == 101
    assert core.ticks[-1] == pytest.approx(0.2, abs=1e-9)
    assert all(t == pytest.approx(k * 0.002, abs=1e-9) for k, t in enumerate(core.ticks))
    assert stats.overruns == 0 and stats.jitter_max_us == pytest.approx(0.0, abs=1e-3)
    assert stats.compute_p50_us == pytest.approx(1300.0, rel=1e-6)


def test_an_overrun_skips_the_missed_deadlines() -> None:
    core, stats = _run(lambda k: 0.0051 if k == 10 else 0.0005)   # one 2.5-period tick
    assert stats.overruns == 1 and stats.missed == 2
    gaps = [b - a for a, b in zip(core.ticks, core.ticks[1:], strict=False)]
    assert max(gaps) == pytest.approx(0.006, abs=1e-9)              # back on the grid
    assert all(round(t / 0.002, 6).is_integer() for t in core.ticks)
    assert core.overruns == 1
    assert stats.jitter_max_us == pytest.approx(4000.0, rel=1e-6)


def test_a_pause_is_counted_logged_and_measured(caplog) -> None:
    # tick 10 stalls the loop for 40 ms (a page fault, a collector pass, a neighbour)
    with caplog.at_level("WARNING", logger="firmware_py.runtime.loop"):
        core, stats = _run(lambda k: 0.040 if k == 10 else 0.0005)
    assert stats.pauses == 1
    assert stats.pause_max_us == pytest.approx(42000.0, rel=1e-6)   # 40 ms + the grid's 2
    lines = [r.getMessage() for r in caplog.records if "paused" in r.getMessage()]
    assert len(lines) == 1 and "paused 42.0 ms" in lines[0]
    assert core.loop.pauses == 1                                     # what the core reports
    # told to the core before the tick after it (that tick judges the sensors), with its
    # length beyond the period
    (now, length, ticks_before), = core.pauses
    assert ticks_before == 10 and now == core.ticks[10]
    assert length == pytest.approx(0.040, rel=1e-6)


def test_a_pause_reaches_the_timing_frame_with_its_length() -> None:
    """The 40 ms stall above: the loop's window holds it as the longest period error, and
    the ControllerTiming frame built from that window carries it (up to 65.5 ms)."""
    import can_protocol as cp

    _, stats = _run(lambda k: 0.040 if k == 10 else 0.0005)
    assert stats.jitter_max_us == pytest.approx(40000.0, rel=1e-6)
    cfg = cp.BusConfig()
    frame = cp.Sender(cfg, own_node=cfg.controller).controller_timing(
        stats.compute_p50_us, stats.compute_p99_us, stats.compute_max_us, stats.jitter_max_us)
    assert cp.Receiver(cfg).decode(frame).jitter_max_us == 40000


def test_no_pause_without_a_stall() -> None:
    core, stats = _run(lambda k: 0.0019)               # 95 % of the period, never late
    assert stats.pauses == 0 and stats.pause_max_us == 0.0
    assert core.pauses == []


def _spin(cpu_s: float) -> float:
    # burns ``cpu_s`` of this thread's CPU time; no simulated time passes
    end = time.thread_time() + cpu_s
    while time.thread_time() < end:
        pass
    return 0.0005


def test_the_loop_reports_its_cpu_time_per_period() -> None:
    """``cpu_p50_us`` / ``cpu_mean_us``: the loop thread's CPU time per period. A tick that
    burns 1 ms of CPU reports at least that; a loop whose ticks burn nothing reports far
    less (the fake clock's waits cost no CPU)."""
    _, busy = _run(lambda k: _spin(0.001), duration=0.05)
    assert busy.ticks == 26
    assert busy.cpu_p50_us >= 1000.0 and busy.cpu_mean_us >= 1000.0
    _, idle = _run(lambda k: 0.0005, duration=0.05)
    assert 0.0 < idle.cpu_p50_us < 1000.0


class CountingCollector:
    """Records what the loop tells the collector policy."""

    def __init__(self) -> None:
        self.calls: list[bool] = []

    def after_tick(self, torque_on: bool) -> int:
        self.calls.append(torque_on)
        return -1

    def stats(self):
        from can_protocol.collector import CollectorStats
        return CollectorStats(passes=(len(self.calls), 0, 0))


def test_the_collector_runs_after_every_tick_with_the_torque_state() -> None:
    clock = FakeClock()
    core = StubCore(clock, lambda k: 0.0005)
    states = iter(["ready"] * 20 + ["running"] * 1000)

    def tick(now, _tick=core.tick):
        core.state = next(states)
        return _tick(now)

    core.tick = tick
    collector = CountingCollector()
    bus = SleepBus(clock)
    stats = run_realtime(core, bus, 0.002, duration_s=0.2, clock=clock, collector=collector)
    bus.shutdown()
    assert len(collector.calls) == len(core.ticks) == 101
    assert collector.calls[:20] == [False] * 20 and all(collector.calls[20:])
    assert stats.gc_passes == (101, 0, 0)           # the policy's figures reach the stats


# -- a controller that never keeps up ------------------------------------------------------

BUS = cp.BusConfig()
TORQUE_IDS = {cp.frame_id(BUS, cp.Function.TORQUE_CMD, n) for n in BUS.motors}


class BehindClock(FakeClock):
    """Every reading ``step`` later: longer than a period, so always behind."""

    def __init__(self, step: float) -> None:
        super().__init__()
        self.step = step

    def __call__(self) -> float:
        self.t += self.step
        return self.t


class RobotBus(can.BusABC):
    """A robot at rest on a queue: after each controller tick it queues one period's
    sensor and drive status frames, and an arm command once it has seen READY (what the
    emulator does)."""

    def __init__(self) -> None:
        super().__init__(channel="robot")
        self.tx = cp.Sender(BUS, own_node=BUS.bench)
        self.rx = cp.Receiver(BUS)
        self.queue: deque[can.Message] = deque()
        self.sent: list[can.Message] = []
        self.read = 0
        self.timeouts: set[float] = set()
        self.armed_sent = False

    def send(self, msg, timeout=None):
        self.sent.append(msg)
        value = self.rx.decode(msg)
        if (isinstance(value, cp.ControllerStatus) and not self.armed_sent
                and value.state == cp.ControllerState.READY):
            self.queue.append(self.tx.arm_cmd(BUS.controller, cp.ArmCommand.ARM))
            self.armed_sent = True

    def period(self) -> None:
        tx = self.tx
        self.queue.extend([tx.imu_gyro(0.0, 0.0, 0.0), tx.imu_accel(0.0, 0.0, 9.81)]
                          + [tx.encoder(n, 0.0, 0.0) for n in BUS.motors]
                          + [tx.motor_status(n, cp.MotorState.ARMED, cp.MotorFault.NONE,
                                             0.0, 0.0, 24.0) for n in BUS.motors])

    def recv(self, timeout=None):
        self.timeouts.add(timeout)
        if self.queue:
            self.read += 1
            return self.queue.popleft()
        return None

    def _recv_internal(self, timeout):
        return None, False


class SlowCore:
    """The real core; after each tick the robot queues its next period's frames (and
    ``flood`` position fixes more), and a disarm after the 20th running tick."""

    def __init__(self, core, bus: RobotBus, flood: int = 0) -> None:
        self.core, self.bus, self.flood = core, bus, flood
        self.reads: list[int] = []
        self.states: list[str] = []

    def __getattr__(self, name):
        return getattr(self.core, name)

    def tick(self, now):
        self.reads.append(self.bus.read)
        frames = self.core.tick(now)
        self.states.append(self.core.state)
        self.bus.period()
        if self.states.count("running") == 20 and self.states[-1] == "running":
            self.bus.queue.append(self.bus.tx.arm_cmd(BUS.controller, cp.ArmCommand.DISARM))
        for _ in range(self.flood):
            self.bus.queue.append(self.bus.tx.position_fix(0.0, 0.0, 0.01, 0.0))
        return frames


@pytest.fixture(scope="module")
def slow_config():
    from hil_bench.hil.setup import scenario_with
    # 500 Hz; a tick here lasts about 15 periods of the clock below, so the streams are
    # stale only after 50, and every tick overruns
    return scenario_with({"scenario": {"duration_s": 1.0},
                          "runtime": {"stale_periods": 50,
                                      "overrun_limit": 100000}}).controller


def _slow_run(config, flood: int = 0, seconds: float = 3.0):
    from firmware_py.runtime.core import ControllerCore
    bus = RobotBus()
    bus.period()
    slow = SlowCore(ControllerCore(config), bus, flood)
    clock = BehindClock(1.5 * slow.core.dt)
    stats = run_realtime(slow, bus, slow.core.dt, duration_s=seconds, clock=clock)
    bus.shutdown()
    return slow, bus, stats


def test_a_controller_behind_every_deadline_still_takes_arm_and_disarm(slow_config) -> None:
    slow, bus, stats = _slow_run(slow_config)
    assert stats.overruns == stats.ticks > 50           # every tick is late
    assert bus.timeouts == {0.0}                        # and never waits
    assert bus.armed_sent and "ready" in slow.states
    first = slow.states.index("running")
    assert slow.states.index("ready") < first < 10
    # the disarm queued after the 20th running tick is taken at the next tick
    assert slow.states[first:first + 20] == ["running"] * 20
    assert "running" not in slow.states[first + 20:]
    assert len(bus.queue) == 6        # only the frames queued after the last tick are left
    torques = [m for m in bus.sent if m.arbitration_id in TORQUE_IDS]
    assert len(torques) == 2 * stats.ticks


def test_a_flood_cannot_starve_the_late_controller(slow_config) -> None:
    slow, bus, stats = _slow_run(slow_config, flood=500, seconds=10.0)
    reads = [b - a for a, b in zip(slow.reads, slow.reads[1:], strict=False)]
    assert stats.ticks == len(slow.reads) > 20          # it kept ticking
    assert max(reads) == LATE_READS                     # at most the bound per tick
