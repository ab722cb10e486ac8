"""Setpoint frames end to end in the controller core: `firmware-py command drive` frames,
the core's intake while running, braking to `holding` when they stop (not a fault)."""

from __future__ import annotations

from pathlib import Path

import can
import numpy as np
import pytest

import can_protocol as cp
from firmware_py.runtime.core import ControllerCore
from firmware_py.runtime.operator import send_setpoints, teleop_key
from hil_bench.hil.setup import scenario_with

BUS = cp.BusConfig()
T = 0.002


def test_drive_sends_protected_setpoints_with_continuing_counters(tmp_path: Path) -> None:
    state = tmp_path / "operator.json"
    with can.Bus(interface="virtual", channel="sp-test", ignore_config=True) as tx, \
            can.Bus(interface="virtual", channel="sp-test", ignore_config=True) as rxbus:
        rx = cp.Receiver(BUS)
        n1 = send_setpoints(tx, 0.25, -0.1, 0.5, state_file=state, sleep=lambda s: None)
        n2 = send_setpoints(tx, 0.0, 0.3, 0.1, state_file=state, sleep=lambda s: None)
        got = [rx.decode(rxbus.recv(timeout=1.0)) for _ in range(n1 + n2)]
    assert (n1, n2) == (10, 2)
    assert [g.counter for g in got] == [k % 16 for k in range(12)]
    assert all(isinstance(g, cp.Setpoint) and g.node == BUS.controller for g in got)
    assert (got[0].vx, got[0].vy, got[-1].vx, got[-1].vy) == (0.25, -0.1, 0.0, 0.3)


def test_teleop_keys_change_the_velocity_within_the_limit() -> None:
    v = (0.0, 0.0)
    for key in ["KEY_UP"] * 20 + ["KEY_LEFT"]:
        v = teleop_key(*v, key, 0.05, 0.5)[:2]
    assert np.hypot(*v) <= 0.5 + 1e-12 and v[1] > 0
    assert teleop_key(*v, " ", 0.05, 0.5) == (0.0, 0.0, False)
    assert teleop_key(*v, "q", 0.05, 0.5)[2] is True


class Robot:
    def __init__(self) -> None:
        self.tx = cp.Sender(BUS, own_node=BUS.bench)

    def frames(self, t: float) -> list[can.Message]:
        return ([self.tx.imu_gyro(0.0, 0.0, 0.0, timestamp=t),
                 self.tx.imu_accel(0.0, 0.0, 9.81, timestamp=t)]
                + [self.tx.encoder(n, 0.0, 0.0, timestamp=t) for n in BUS.motors]
                + [self.tx.motor_status(n, cp.MotorState.ARMED, cp.MotorFault.NONE, 0.0, 0.0,
                                        24.0, timestamp=t) for n in BUS.motors])


def test_the_core_drives_on_setpoints_and_holds_when_they_stop() -> None:
    config = scenario_with({"scenario": {"duration_s": 1.0},
                            "reference": {"kind": "setpoint", "timeout_s": 0.2}}).controller
    core, robot = ControllerCore(config), Robot()
    gen = core.law.setpoints
    assert gen is not None

    def tick(k: int, extra=()) -> None:
        t = k * T
        for m in robot.frames(t) + list(extra):
            core.handle(m, t)
        core.tick(t)

    tick(0, [robot.tx.setpoint(BUS.controller, 0.3, 0.0, timestamp=0.0)])  # before running
    assert gen.state == "holding"
    tick(1, [robot.tx.arm_cmd(BUS.controller, cp.ArmCommand.ARM, timestamp=T)])
    assert core.state == "running"
    speeds, states = [], []
    for k in range(2, 1000):
        extra = [robot.tx.setpoint(BUS.controller, 0.2, 0.1)] if k < 400 and k % 25 == 0 else []
        tick(k, extra)
        r = core.law.reference.at(core.law_time)
        speeds.append(float(np.hypot(r[5], r[6])))
        states.append(gen.state)
    assert core.state == "running" and core.fault_reason is None
    assert max(speeds) == pytest.approx(np.hypot(0.2, 0.1), abs=1e-9)
    assert "driving" in states and "braking" in states and states[-1] == "holding"
    assert speeds[-1] == 0.0


def test_fuzzed_setpoint_frames_keep_the_reference_within_the_limits() -> None:
    config = scenario_with({"scenario": {"duration_s": 1.0},
                            "reference": {"kind": "setpoint", "timeout_s": 0.2}}).controller
    core, robot = ControllerCore(config), Robot()
    lim = core.law.setpoints.lim
    rng = np.random.default_rng(7)
    fid = cp.frame_id(BUS, cp.Function.SETPOINT, BUS.controller)

    def tick(k: int, extra=()) -> None:
        t = k * T
        for m in robot.frames(t) + list(extra):
            core.handle(m, t)
        core.tick(t)

    tid = cp.frame_id(BUS, cp.Function.TARGET_POINT, BUS.controller)
    tick(0)
    tick(1, [robot.tx.arm_cmd(BUS.controller, cp.ArmCommand.ARM, timestamp=T)])
    rows = []
    for k in range(2, 1500):
        extra = []
        if rng.random() < 0.3:                        # valid frames with any in-range values
            extra.append(robot.tx.setpoint(BUS.controller, *rng.uniform(-2.0, 2.0, 2)))
        if rng.random() < 0.05:                       # target points anywhere in range
            extra.append(robot.tx.target_point(BUS.controller, *rng.uniform(-30.0, 30.0, 2),
                                               speed=float(rng.choice([0.0, 0.05, 0.75]))))
        if rng.random() < 0.005:                      # random payloads (CRC mostly wrong)
            data = bytes(rng.integers(0, 256, int(rng.integers(0, 9))).tolist())
            extra.append(can.Message(arbitration_id=rng.choice([fid, tid]),
                                     is_extended_id=False, data=data))
        tick(k, extra)
        if core.state == "running":       # (a faulted core no longer advances it)
            rows.append(core.law.reference.at(core.law_time))
    assert len(rows) > 1000
    r = np.array(rows)
    assert np.hypot(r[:, 5], r[:, 6]).max() <= lim.speed * (1 + 1e-6) + lim.jerk * T * T
    assert np.hypot(r[:, 10], r[:, 11]).max() <= lim.acc * (1 + 1e-9)
    assert core.state in ("running", "fault")


def test_status_frames_say_holding_when_setpoints_stop_and_running_when_they_resume(
        caplog: pytest.LogCaptureFixture) -> None:
    config = scenario_with({"scenario": {"duration_s": 1.0},
                            "reference": {"kind": "setpoint", "timeout_s": 0.2}}).controller
    core, robot = ControllerCore(config), Robot()
    rx = cp.Receiver(BUS)
    status: list[tuple[int, cp.ControllerState, cp.FaultReason]] = []

    def tick(k: int, extra=()) -> None:
        t = k * T
        for m in robot.frames(t) + list(extra):
            core.handle(m, t)
        for m in core.tick(t):
            f = rx.decode(m)
            if isinstance(f, cp.ControllerStatus):
                status.append((k, f.state, f.fault_reason))

    caplog.set_level("INFO", logger="firmware_py.runtime.core")
    tick(0)
    tick(1, [robot.tx.arm_cmd(BUS.controller, cp.ArmCommand.ARM, timestamp=T)])
    # setpoints every 50 ms from step 100 to 400, none until 800, then again
    for k in range(2, 1000):
        live = (100 <= k < 400 or k >= 800) and k % 25 == 0
        tick(k, [robot.tx.setpoint(BUS.controller, 0.2, 0.0)] if live else [])
    states = [s for _, s, _ in status]
    H, R = cp.ControllerState.HOLDING, cp.ControllerState.RUNNING
    assert all(r == cp.FaultReason.NONE for _, _, r in status)
    assert core.state == "running" and core.fault_reason is None
    # held before the first setpoint, running on them, holding from the timeout
    # (step 375 + 0.2 s = 475) until the next one (800), then running again
    changes = [(k, s) for (k, s, _), prev in zip(status, [None] + states[:-1], strict=True)
               if s != prev]
    # (armed and running start in one tick: ARMED is never announced)
    assert changes == [(0, cp.ControllerState.READY), (1, H), (100, R), (475, H), (800, R)]
    # the status period (10 Hz) goes on while holding: frames say HOLDING, not a fault
    assert sum(1 for k, s, _ in status if 477 <= k < 800 and s == H) >= 6
    text = caplog.text
    assert "braking to rest (holding)" in text and "at rest, holding" in text
    assert text.count("setpoints: driving") == 2


def test_a_target_point_frame_is_reached_at_rest_and_announced_holding() -> None:
    config = scenario_with({"scenario": {"duration_s": 1.0},
                            "reference": {"kind": "setpoint", "timeout_s": 0.2}}).controller
    core, robot = ControllerCore(config), Robot()
    rx = cp.Receiver(BUS)
    x0 = core.law.reference.at(0.0)[:2]
    goal = (float(x0[0]) + 0.3, float(x0[1]) - 0.2)
    status = []

    def tick(k: int, extra=()) -> None:
        t = k * T
        for m in robot.frames(t) + list(extra):
            core.handle(m, t)
        for m in core.tick(t):
            f = rx.decode(m)
            if isinstance(f, cp.ControllerStatus):
                status.append((k, f.state))

    tick(0)
    tick(1, [robot.tx.arm_cmd(BUS.controller, cp.ArmCommand.ARM, timestamp=T)])
    for k in range(2, 3000):       # sent 3 times 50 ms apart, as `command drive --to`
        tick(k, [robot.tx.target_point(BUS.controller, *goal, speed=0.2)]
             if k in (50, 75, 100) else [])
    r = core.law.reference.at(core.law_time)
    assert core.state == "running" and core.fault_reason is None
    assert (r[0], r[1]) == pytest.approx(goal, abs=1e-6) and r[5] == r[6] == 0.0
    H, R = cp.ControllerState.HOLDING, cp.ControllerState.RUNNING
    changes = [(k, s) for (k, s), prev in zip(status, [None] + status[:-1], strict=True)
               if prev is None or s != prev[1]]
    assert [s for _, s in changes][-3:] == [H, R, H] and changes[-2][0] == 50
    assert changes[-1][0] > 50 + int(1.8 / 0.2 / T / 10)        # not before it could arrive
