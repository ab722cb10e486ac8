"""The controller core's parts on their own interfaces: the law's period step (the law's
own, or the sampled one), the intake with stand-in collaborators, the status/setpoint
reporter; and the core's source naming no law."""

from __future__ import annotations

import ast
import logging
import math
from pathlib import Path

import numpy as np
import pytest

import can_protocol as cp
from firmware_py.control.ball_robot_period import BallRobotPeriod, ball_robot_period
from firmware_py.control.interface import SampledPeriod, period_step
from firmware_py.runtime.core import ControllerCore
from firmware_py.runtime.intake import STREAMS, FrameIntake
from firmware_py.runtime.limits import TorqueLimiter
from firmware_py.runtime.output import StatusReporter
from firmware_py.runtime.stats import LoopStats
from firmware_py.runtime.supervisor import Supervisor
from tests.runtime.test_core import BUS, FakeLaw, running_core, step, torques

RUNTIME = Path(__file__).resolve().parents[2] / "firmware_py" / "runtime"


@pytest.fixture(scope="module")
def core_config():
    from hil_bench.hil.setup import scenario_with

    return scenario_with({"scenario": {"duration_s": 1.0}}).controller


# -- the law's period step ---------------------------------------------------------------
class _ConstStep:
    """A period step of a law's own: a constant torque, the law times it was run at."""

    def __init__(self) -> None:
        self.z, self.diag, self.times = np.zeros(1), np.zeros(1), []

    def reset(self) -> None:
        self.z = np.zeros(1)

    def run(self, t: float) -> np.ndarray:
        self.times.append(t)
        return np.array([0.25, -0.25])


class OwnStepLaw(FakeLaw):
    def __init__(self, law) -> None:
        super().__init__(law)
        self.built = _ConstStep()

    def period_step(self, estimator, limiter, dt, meas, fault, advance=None):
        return self.built


def test_the_core_runs_the_period_step_the_law_builds(core_config) -> None:
    core, robot = running_core(core_config)
    law = OwnStepLaw(core.law)
    core.law = law
    out = [torques(step(core, robot, k)) for k in (2, 3, 4)]
    assert all([c.torque_nm for c in cmds] == pytest.approx([0.25, -0.25], abs=1e-3)
               for cmds in out)
    # law time counts from the release at the arming tick (k = 1)
    assert law.built.times == pytest.approx([0.002, 0.004, 0.006])
    assert core.z is law.built.z and core.state == "running"


def test_period_step_takes_the_law_s_own_or_the_sampled_one(core_config) -> None:
    core = ControllerCore(core_config)
    law, est, lim = core.law, core.estimator, TorqueLimiter(1.0, 10.0)
    meas, fault = np.zeros(12), (lambda reason: None)
    assert type(period_step(law, est, lim, core.dt, meas, fault)) is BallRobotPeriod
    # live setpoints, another estimator, a law that builds none: the sampled period
    assert type(period_step(law, est, lim, core.dt, meas, fault, advance=lambda t: None)) \
        is SampledPeriod
    from firmware_py.runtime.passthrough import PassThroughEstimator
    other = PassThroughEstimator(0.2, (1.0, 0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0))
    assert type(period_step(law, other, lim, core.dt, meas, fault)) is SampledPeriod
    assert type(period_step(FakeLaw(law), est, lim, core.dt, meas, fault)) is SampledPeriod
    # the build's warm-up ran the law's own period: its kernel is compiled (or loaded)
    assert ball_robot_period.signatures


def test_the_compiled_and_the_sampled_period_agree_bit_for_bit(core_config) -> None:
    core = ControllerCore(core_config)
    est = core.estimator
    for k in range(1, 40):          # a turning shell and swinging pendulums
        est.predict_update_imu(core.dt, np.array([0.3, -0.2, 0.1]),
                               np.array([0.4, 0.2, 9.7]), k * core.dt)
        est.update_encoders(np.array([0.05, -0.03]), np.array([0.4, -0.2]), k * core.dt)
    steps, faults = [], ([], [])
    for kind, found in zip((BallRobotPeriod, SampledPeriod), faults, strict=True):
        s = kind(core.law, est, TorqueLimiter(1.5, 100.0), core.dt, np.zeros(12), found.append)
        s.limiter.prev[:] = (0.1, -0.1)
        steps.append(s)
    for t in (0.05, 0.052, 0.054):
        taus = [s.run(t) for s in steps]
        np.testing.assert_array_equal(taus[0], taus[1])
        for name in ("z", "diag", "meas"):
            np.testing.assert_array_equal(getattr(steps[0], name), getattr(steps[1], name))
        np.testing.assert_array_equal(steps[0].limiter.prev, steps[1].limiter.prev)
    assert faults == ([], [])
    est.dq[1] = math.inf            # a non-finite measured state: the same fault, no torque
    assert [s.run(0.056) for s in steps] == [None, None]
    assert faults == (["estimator_nonfinite"], ["estimator_nonfinite"])


def test_the_core_s_source_names_no_law() -> None:
    for name in ("core.py", "intake.py", "output.py", "build.py"):
        tree = ast.parse((RUNTIME / name).read_text())
        imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
        assert not {m for m in imported if m and m.startswith("firmware_py.control.ball")}, name
        names = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
        assert not names & {"BallRobotLaw", "BallRobotPeriod"}, name


# -- the intake on its declared collaborators --------------------------------------------
class _Drives:
    """A family on the contract's own motor frames, as the native one: its encoder frames
    become the intake's joint samples."""

    raw_ids, raw_extended = frozenset(), False

    def __init__(self, intake) -> None:
        self._sample = intake.joint_sample
        self._joint_of = {n: j for j, n in enumerate(BUS.motors)}

    def contract_handlers(self):
        return {cp.Encoder: self._take_encoder}

    def _take_encoder(self, value, now):
        self._sample(self._joint_of[value.node], value.angle_rad, value.velocity_rad_s, now)

    def handle_raw(self, msg, now):  # pragma: no cover - no raw ids
        raise AssertionError


class _Estimator:
    def __init__(self) -> None:
        self.calls: list[tuple] = []

    def predict(self, dt):
        self.calls.append(("predict", dt))

    def update_imu(self, gyro, accel, now):
        self.calls.append(("imu", tuple(gyro), tuple(accel), now))

    def update_encoders(self, q, dq, now):
        self.calls.append(("enc", tuple(q), tuple(dq), now))


def _intake():
    sup = Supervisor(STREAMS, 0.002)
    seen: dict[str, list] = {"fault": [], "command": [], "estop": []}
    intake = FrameIntake(BUS, cp.Receiver(BUS), sup,
                         lambda reason, detail: seen["fault"].append((reason, detail)),
                         lambda command, now: seen["command"].append((command, now)),
                         lambda now: seen["estop"].append(now))
    intake.connect(_Drives(intake))
    return intake, sup, seen


def test_the_intake_buffers_a_period_s_samples_for_the_estimator() -> None:
    intake, sup, _ = _intake()
    tx = cp.Sender(BUS, own_node=BUS.bench)
    intake.handle_all([tx.imu_gyro(0.5, 0.0, -0.5), tx.imu_accel(0.0, 0.0, 9.81),
                       tx.encoder(BUS.motors[1], 0.25, -1.0)], 0.01)
    assert sup.last_seen["imu_gyro"] == sup.last_seen["encoder_1"] == 0.01
    assert sup.last_seen["encoder_0"] == -math.inf
    est = _Estimator()
    intake.feed(est, 0.002, 0.01)
    assert [c[0] for c in est.calls] == ["predict", "imu", "enc"]
    assert est.calls[1][1:] == (pytest.approx((0.5, 0.0, -0.5), abs=2e-3),
                                pytest.approx((0.0, 0.0, 9.81), abs=2e-2), 0.01)
    assert est.calls[2][1:] == (pytest.approx((0.0, 0.25), abs=1e-3),
                                pytest.approx((0.0, -1.0), abs=1e-2), 0.01)
    intake.feed(est, 0.002, 0.012)          # nothing new: a prediction only
    assert est.calls[3:] == [("predict", 0.002)]
    intake.joint_sample(0, 0.1, 0.2, 0.014)  # a drive family's own frames
    intake.feed(est, 0.002, 0.014)
    assert est.calls[5][0] == "enc" and est.calls[5][1][0] == 0.1 and est.calls[5][2][0] == 0.2


def test_the_intake_hands_commands_on_and_counts_rejections() -> None:
    intake, sup, seen = _intake()
    tx = cp.Sender(BUS, own_node=BUS.bench)
    intake.handle(tx.arm_cmd(BUS.controller, cp.ArmCommand.ARM), 0.1)
    intake.handle(tx.estop(cp.FaultReason.ESTOP), 0.2)
    bad = tx.imu_gyro(0.0, 0.0, 0.0)
    bad.data[0] ^= 1
    intake.handle(bad, 0.3)
    step = tx.step(7, 40_000)
    assert intake.step_of(step) == (7, 0.04)
    intake.handle(step, 0.3)
    assert seen["command"] == [(cp.ArmCommand.ARM, 0.1)] and seen["estop"] == [0.2]
    assert sup.rejections_total == 1
    assert intake.last_rejected_function == int(cp.Function.IMU_GYRO)
    assert intake.pending_step == (7, 0.04)


# -- the status/setpoint reporter ----------------------------------------------------------
class _Gen:
    state, timeout_s = "holding", 0.3

    def __init__(self) -> None:
        self.advanced: list[float] = []

    def reset(self) -> None:
        self.state = "holding"

    def advance(self, t: float) -> None:
        self.advanced.append(t)
        self.state = "driving" if len(self.advanced) < 3 else "braking"


def test_the_reporter_announces_holding_and_logs_each_setpoint_change(caplog) -> None:
    sup = Supervisor(STREAMS, 0.002)
    gen = _Gen()
    rep = StatusReporter(0.1, cp.Sender(BUS, own_node=BUS.controller), cp.Receiver(BUS), sup,
                         BUS.controller, gen, object())
    sup.state = "running"
    rep.start(1.0)
    assert rep.announced_state() == "holding" and rep.due(1.0)
    frames = rep.status(1.0, LoopStats(), 0)
    state = cp.decode_payload(cp.Function.CONTROLLER_STATUS, BUS.controller,
                              bytes(frames[0].data)).state
    assert state == cp.ControllerState.HOLDING and not rep.due(1.05) and rep.due(1.1)
    with caplog.at_level(logging.INFO, logger="firmware_py.runtime.core"):
        rep.advance(0.002)
        assert rep.announced_state() == "running" and rep.due(1.01)   # a change: at once
        for t in (0.004, 0.006, 0.008):
            rep.advance(t)
    assert gen.advanced == [0.002, 0.004, 0.006, 0.008]
    assert [r.getMessage().split(":")[1].split(" at")[0].strip() for r in caplog.records] == \
        ["driving", "none for 0.30 s"]
    assert rep.announced_state() == "holding"
