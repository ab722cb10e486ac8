"""ControllerCore on hand-made frames: state machine, faults, limits, determinism."""

from __future__ import annotations

import can
import numpy as np
import pytest

import can_protocol as cp
from firmware_py.control.interface import FAULT_SINGULAR_GAIN
from firmware_py.runtime.core import ControllerCore
from firmware_py.runtime.loop import bus_error_kind, send_frames
from hil_bench.hil.setup import scenario_with

T = 0.002
BUS = cp.BusConfig()
TORQUE_IDS = {cp.frame_id(BUS, cp.Function.TORQUE_CMD, n): n for n in BUS.motors}


@pytest.fixture(scope="module")
def config():
    # a short scenario: the reference is integrated over its duration at construction
    return scenario_with({"scenario": {"duration_s": 1.0}}).controller


class Robot:
    """The sensor side: a robot at rest sending every stream each period."""

    def __init__(self) -> None:
        self.tx = cp.Sender(BUS, own_node=BUS.bench)

    def sensors(self, t: float, streams=("gyro", "accel", "enc")) -> list[can.Message]:
        out = []
        if "gyro" in streams:
            out.append(self.tx.imu_gyro(0.0, 0.0, 0.0, timestamp=t))
        if "accel" in streams:
            out.append(self.tx.imu_accel(0.0, 0.0, 9.81, timestamp=t))
        if "enc" in streams:
            out += [self.tx.encoder(n, 0.0, 0.0, timestamp=t) for n in BUS.motors]
        return out

    def status(self, t: float, state=cp.MotorState.ARMED, fault=cp.MotorFault.NONE):
        return [self.tx.motor_status(n, state, fault, 0.0, 0.0, 24.0, timestamp=t)
                for n in BUS.motors]

    def arm(self, t: float, command=cp.ArmCommand.ARM) -> can.Message:
        return self.tx.arm_cmd(BUS.controller, command, timestamp=t)


def torques(frames: list[can.Message]) -> list[cp.TorqueCmd]:
    return [cp.decode_torque_cmd(TORQUE_IDS[m.arbitration_id], bytes(m.data))
            for m in frames if m.arbitration_id in TORQUE_IDS]


def step(core: ControllerCore, robot: Robot, k: int, extra=(), streams=("gyro", "accel", "enc"),
         status: bool = True):
    t = k * T
    for m in robot.sensors(t, streams) + (robot.status(t) if status else []) + list(extra):
        core.handle(m, t)
    return core.tick(t)


def running_core(config) -> tuple[ControllerCore, Robot]:
    core, robot = ControllerCore(config), Robot()
    step(core, robot, 0)
    assert core.state == "ready"
    step(core, robot, 1, extra=[robot.arm(T)])
    assert core.state == "running"
    return core, robot


class FakeLaw:
    """Wraps the real law and overrides its output."""

    def __init__(self, law, tau=None, code=0.0) -> None:
        self._law, self._tau, self._code = law, tau, code
        self.n_tau, self.reference, self.diag_names = law.n_tau, law.reference, law.diag_names

    def reset(self):
        return self._law.reset()

    def step(self, t, meas, z):
        tau, z_new, diag = self._law.step(t, meas, z)
        diag = diag.copy()
        diag[0] = self._code
        return (tau if self._tau is None else np.array(self._tau, float)), z_new, diag


def test_arming_needs_fresh_sensors_and_an_explicit_command(config) -> None:
    core, robot = ControllerCore(config), Robot()
    out = step(core, robot, 0, streams=("gyro", "accel"))          # no encoders yet
    assert core.state == "waiting_for_sensors"
    assert all(c.mode == cp.TorqueMode.IDLE and c.torque_nm == 0 for c in torques(out))
    step(core, robot, 1, extra=[robot.arm(T)], streams=("gyro", "accel"))
    assert core.state == "waiting_for_sensors"                     # arm refused
    step(core, robot, 2)
    assert core.state == "ready"                                   # fresh, still disarmed
    for k in range(3, 10):
        assert all(c.torque_nm == 0 for c in torques(step(core, robot, k)))
    out = step(core, robot, 10, extra=[robot.arm(10 * T)])
    assert core.state == "running"
    ids = [m.arbitration_id for m in out]
    arm_ids = [cp.frame_id(BUS, cp.Function.ARM_CMD, n) for n in BUS.motors]
    assert ids[:2] == arm_ids                                      # drives armed first
    assert all(c.mode == cp.TorqueMode.TORQUE for c in torques(out))


def test_status_frame_reports_state_and_reason(config) -> None:
    core, robot = running_core(config)
    out = step(core, robot, 2, streams=("accel", "enc"))
    out += step(core, robot, 3, streams=("accel", "enc"))
    out += step(core, robot, 4, streams=("accel", "enc"))
    assert core.state == "running"                                 # 3 periods: still fresh
    out = step(core, robot, 5, streams=("accel", "enc"))
    assert core.state == "fault" and core.fault_reason == "sensor_stale:imu_gyro"
    assert all(c.torque_nm == 0 and c.mode == cp.TorqueMode.IDLE for c in torques(out))
    status = [cp.decode_payload(cp.Function.CONTROLLER_STATUS, BUS.controller, bytes(m.data))
              for m in out if m.arbitration_id == 0x281]
    assert status[0].state == cp.ControllerState.FAULT
    assert status[0].fault_reason == cp.FaultReason.SENSOR_STALE
    assert status[0].fault_detail == int(cp.Function.IMU_GYRO)


def test_fault_latches_until_explicit_rearm(config) -> None:
    core, robot = running_core(config)
    core.report_bus_error("enobufs", 2 * T)
    assert core.state == "fault" and core.fault_reason == "bus_error:enobufs"
    for k in range(2, 8):
        assert all(c.torque_nm == 0 for c in torques(step(core, robot, k)))
    step(core, robot, 8, extra=[robot.arm(8 * T)])
    assert core.state == "running" and core.fault_reason is None


def test_enobufs_on_send_is_a_bus_fault(config) -> None:
    class FullBus(can.BusABC):
        def __init__(self) -> None:
            super().__init__(channel="full")

        def send(self, msg, timeout=None):
            raise can.CanOperationError("Transmit buffer full", error_code=105)

        def _recv_internal(self, timeout):
            return None, False

    core, robot = running_core(config)
    bus = FullBus()
    failed = send_frames(core, bus, step(core, robot, 2), 2 * T)
    assert failed > 0 and core.fault_reason == "bus_error:enobufs"
    assert bus_error_kind(can.CanOperationError("other", error_code=5)) == "bus_error"
    assert all(c.torque_nm == 0 for c in torques(step(core, robot, 3)))
    bus.shutdown()


@pytest.mark.parametrize("tau,code,reason", [
    ([np.nan, 0.0], 0.0, "law_nonfinite"),
    ([0.1, 0.1], float(FAULT_SINGULAR_GAIN), "singularity"),
])
def test_law_faults_give_zero_torque_at_once(config, tau, code, reason) -> None:
    core, robot = running_core(config)
    core.law = FakeLaw(core.law, tau=tau, code=code)
    out = step(core, robot, 2)
    assert core.state == "fault" and core.fault_reason.startswith(reason)
    assert all(c.torque_nm == 0 for c in torques(out))


def test_nonfinite_estimate_faults(config) -> None:
    # the general path (a law other than the ball robot's: measured_state, then the law)
    core, robot = running_core(config)
    core.law = FakeLaw(core.law)
    real = core.estimator.measured_state

    def broken(out):
        reason = real(out)
        out[5:8] = np.nan                       # omega
        return reason

    core.estimator.measured_state = broken
    out = step(core, robot, 2)
    assert core.fault_reason == "estimator_nonfinite"
    assert all(c.torque_nm == 0 for c in torques(out))


def test_nonfinite_estimate_faults_in_the_compiled_period(config) -> None:
    # the ball robot's compiled period (runtime.period): a non-finite pendulum rate in
    # the estimator's state reaches the measured state and stops the law
    core, robot = running_core(config)
    est = core.estimator
    real = est.update_encoders

    def broken(q, dq, t):
        accepted = real(q, dq, t)
        est.dq[1] = np.inf
        return accepted

    est.update_encoders = broken
    out = step(core, robot, 2)
    assert core.fault_reason == "estimator_nonfinite"
    assert all(c.torque_nm == 0 for c in torques(out))


def test_torque_and_slew_limits_follow_the_law(config) -> None:
    core, robot = running_core(config)
    core.law = FakeLaw(core.law, tau=[50.0, -50.0])
    rt = config.runtime
    seen = [torques(step(core, robot, k)) for k in range(2, 40)]
    values = np.array([[c.torque_nm for c in s] for s in seen])
    np.testing.assert_allclose(np.abs(np.diff(values[:, 0]))[:3], rt.slew_limit_nm_per_s * T,
                               atol=1e-3)
    assert np.max(np.abs(values)) <= rt.torque_limit_nm + 1e-3
    assert values[-1, 0] == pytest.approx(rt.torque_limit_nm, abs=1e-3)


def test_estop_latches_until_released(config) -> None:
    core, robot = running_core(config)
    estop = robot.tx.estop(cp.FaultReason.OPERATOR, timestamp=2 * T)
    out = step(core, robot, 2, extra=[estop])
    assert core.state == "estop" and all(c.torque_nm == 0 for c in torques(out))
    step(core, robot, 3, extra=[robot.arm(3 * T)])
    assert core.state == "estop"
    step(core, robot, 4, extra=[robot.arm(4 * T, cp.ArmCommand.RELEASE_ESTOP)])
    step(core, robot, 5, extra=[robot.arm(5 * T)])
    assert core.state == "running"


def test_motor_fault_and_repeated_overruns(config) -> None:
    core, robot = running_core(config)
    bad = robot.status(2 * T, state=cp.MotorState.FAULT, fault=cp.MotorFault.WATCHDOG)
    step(core, robot, 2, extra=bad, status=False)
    assert core.fault_reason == f"motor_fault:{BUS.motors[0]}:watchdog"
    core, robot = running_core(config)
    for k in range(2, 2 + config.runtime.overrun_limit):
        core.report_overrun(True)
        step(core, robot, k)
    assert core.fault_reason == "overrun"


def test_same_frames_give_bit_identical_output(config) -> None:
    def run() -> list[bytes]:
        core, robot = running_core(config)
        out: list[bytes] = []
        rng = np.random.default_rng(7)
        for k in range(2, 60):
            t = k * T
            frames = [robot.tx.imu_gyro(*rng.normal(0, 0.1, 3), timestamp=t),
                      robot.tx.imu_accel(*(rng.normal(0, 0.1, 3) + [0, 0, 9.81]), timestamp=t)]
            frames += [robot.tx.encoder(n, *rng.normal(0, 0.01, 2), timestamp=t)
                       for n in BUS.motors]
            for m in frames + robot.status(t):
                core.handle(m, t)
            out += [bytes(m.data) for m in core.tick(t) if m.arbitration_id in TORQUE_IDS]
        return out

    a, b = run(), run()
    assert a == b and len(set(a)) > 10


def test_realtime_loop_survives_a_failing_receive(config) -> None:
    from firmware_py.runtime.loop import run_realtime

    class DownBus(can.BusABC):
        def __init__(self) -> None:
            super().__init__(channel="down")

        def send(self, msg, timeout=None):
            pass

        def _recv_internal(self, timeout):
            raise can.CanOperationError("Network is down", error_code=100)

    core = ControllerCore(config)
    bus = DownBus()
    stats = run_realtime(core, bus, 0.01, duration_s=0.05)
    bus.shutdown()
    assert stats.ticks >= 1 and core.bus_errors >= 1
    assert core.state == "fault" and core.fault_reason == "bus_error:bus_error"


def test_estimator_fault_latched_while_waiting_for_the_first_sensors_is_cleared(
        config, caplog) -> None:
    # the loop ticks from its start; a robot whose IMU comes up 0.3 s after the controller
    # latched estimator_covariance while waiting, and its first arm faulted on the first
    # running tick (seen in every real-time run of three processes)
    core, robot = ControllerCore(config), Robot()
    for k in range(150):
        core.tick(k * T)
    assert core.state == "waiting_for_sensors"
    assert core.estimator.fault_reason == "estimator_covariance"
    step(core, robot, 150)
    assert core.state == "ready" and core.estimator.fault_reason is None
    assert "estimator restarted: estimator_covariance" in caplog.text
    step(core, robot, 151, extra=[robot.arm(151 * T)])
    for k in range(152, 200):
        step(core, robot, k)
    assert core.state == "running", core.fault_reason


def test_arm_refused_while_the_estimator_holds_a_fault_after_a_run(config, caplog) -> None:
    core, robot = running_core(config)
    for k in range(2, 150):                           # the IMU lost while running
        step(core, robot, k, streams=("enc",))
    assert core.state == "fault"
    assert core.estimator.fault_reason == "estimator_covariance"
    step(core, robot, 150, extra=[robot.arm(150 * T, cp.ArmCommand.CLEAR_FAULT)])
    for k in range(151, 160):
        step(core, robot, k)
    assert core.state == "ready"                      # not restarted: the robot has moved
    assert core.estimator.fault_reason == "estimator_covariance"
    out = step(core, robot, 160, extra=[robot.arm(160 * T)])
    assert core.state == "ready"
    assert "arm refused: estimator fault estimator_covariance latched" in caplog.text
    arm_ids = {cp.frame_id(BUS, cp.Function.ARM_CMD, n) for n in BUS.motors}
    assert not arm_ids & {m.arbitration_id for m in out}   # the drives are not armed
    assert all(c.torque_nm == 0 for c in torques(out))


def test_arm_refused_until_every_drive_heartbeat_is_heard(config, caplog) -> None:
    # an arm before the drives' first MotorStatus faulted motor_fault:<node>:heartbeat on
    # the next tick (the real-time operator arms a few ms after ready)
    core, robot = ControllerCore(config), Robot()
    step(core, robot, 0, status=False)
    assert core.state == "ready"
    out = step(core, robot, 1, extra=[robot.arm(T)], status=False)
    assert core.state == "ready", core.fault_reason
    assert "arm refused: no MotorStatus from drive" in caplog.text
    arm_ids = {cp.frame_id(BUS, cp.Function.ARM_CMD, n) for n in BUS.motors}
    assert not arm_ids & {m.arbitration_id for m in out}
    step(core, robot, 2, extra=[robot.arm(2 * T)])      # heard now: armed and running
    assert core.state == "running"


class RaisingLaw(FakeLaw):
    """A law whose step raises (a bug in a law, a value its kernels reject)."""

    def step(self, t, meas, z):
        raise RuntimeError("kernel says no")


def test_an_exception_in_the_law_is_a_fault_with_zero_torque(config, caplog) -> None:
    core, robot = running_core(config)
    core.law = RaisingLaw(core.law)
    with caplog.at_level("ERROR", logger="firmware_py.runtime.core"):
        out = step(core, robot, 2)
    assert core.state == "fault" and core.fault_reason == "law_error:RuntimeError"
    assert torques(out) and all(c.torque_nm == 0 and c.mode == cp.TorqueMode.IDLE
                                for c in torques(out))
    assert "the law raised RuntimeError: kernel says no" in caplog.text
    status_id = cp.frame_id(BUS, cp.Function.CONTROLLER_STATUS, BUS.controller)
    status = [cp.decode_payload(cp.Function.CONTROLLER_STATUS, BUS.controller, bytes(m.data))
              for m in out if m.arbitration_id == status_id]
    assert status and status[-1].fault_reason == cp.FaultReason.OTHER
    assert all(c.torque_nm == 0 for c in torques(step(core, robot, 3)))   # latched


def test_a_torque_the_frames_cannot_carry_is_a_fault_not_an_exception(config, caplog) -> None:
    """A torque outside the DBC's Torque range (a clamp above it: load refuses one in a
    file, here it is forced on the core) makes the encoder raise inside the period: the
    tick ends in a fault and sends zero torque in the same period."""
    core, robot = running_core(config)
    core.law = FakeLaw(core.law, tau=[1000.0, 0.0])
    core.limiter.tau_max = core.limiter.slew = 1e9
    with caplog.at_level("ERROR", logger="firmware_py.runtime.core"):
        out = step(core, robot, 2)
    assert core.state == "fault" and core.fault_reason == "law_error:EncodeError"
    assert "the torque frames raised EncodeError" in caplog.text
    assert torques(out) and all(c.torque_nm == 0 for c in torques(out))
