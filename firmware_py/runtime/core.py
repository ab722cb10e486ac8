"""The controller core: frames in, frames out, no clock, no bus (docs/api-runtime.md).

One control period (:meth:`ControllerCore.tick`) is decode -> estimate -> law -> limit ->
encode:

1. frames received since the last tick were validated by the E2E receiver in
   :meth:`ControllerCore.handle` (integrity rejections feed the fault monitor) and their
   values buffered;
2. the estimator predicts over the elapsed time and takes the buffered IMU/encoder
   readings; its estimate is the law's measured state ``(x(5), omega(3), q(2), dq(2))``
   (``measured_state``: the values of ``estimate()`` the law reads);
3. the law (``[law] kind`` from the registry) gives the torque of eq. (41) or of the
   robot variant, held over the period (zero-order hold);
4. the final torque clamp and slew limit are applied whatever the law did;
   an exception in steps 3-5 is a fault (``law_error:<exception>``, zero torque), never
   the end of the control loop;
5. torque commands (zero and mode IDLE unless ``running``), status frames and, in
   lock-step, the step-done frame are encoded.

Given the same frames at the same times, the frames out are bit-identical.

The core is one object over four files: this one holds the state machine and the
period (supervise, estimate, control, encode); :mod:`firmware_py.runtime.intake` the
frame validation, the per-type handlers and the operator's commands;
:mod:`firmware_py.runtime.output` the status/timing and exit frames;
:mod:`firmware_py.runtime.build` the estimator's construction and the kernels' warm-up;
:mod:`firmware_py.runtime.period` the compiled law side of a period (measured state, law,
limits) for the shell EKF and the ``ball_robot`` law.
"""

from __future__ import annotations

import logging
import math

import can
import numpy as np

import can_protocol as cp
from firmware_py.config.controller import ControllerConfig
from firmware_py.config.runtime import RuntimeConfig
from firmware_py.config.typed import ConfigError
from firmware_py.control import registry
from firmware_py.control.ball_robot import BALL_ROBOT_DIAG, BallRobotLaw
from firmware_py.control.interface import (
    FAULT_CHART,
    FAULT_NONFINITE,
    FAULT_SINGULAR_GAIN,
    fault_reason,
)
from firmware_py.drives import make_drives
from firmware_py.estimation.estimator import ShellEstimator
from firmware_py.model.kinematics import contact_to_quat
from firmware_py.runtime.build import make_estimator, warm_up
from firmware_py.runtime.fixes import take_fixes
from firmware_py.runtime.intake import STREAM_FUNCTION, STREAMS, FrameIntake, receive_filters
from firmware_py.runtime.limits import TorqueLimiter
from firmware_py.runtime.output import FrameOutput, reason_code
from firmware_py.runtime.period import STAGE_LIMITED, STAGE_MEASURED, ball_robot_period
from firmware_py.runtime.stats import LoopStats
from firmware_py.runtime.supervisor import Supervisor

__all__ = ["ControllerCore", "STREAMS", "reason_code", "receive_filters"]

log = logging.getLogger(__name__)

# enum members of every tick, looked up once (``cp.StepStatus.OK`` is a descriptor
# call in Python 3.11)
_STEP_OK, _STEP_FAULT = cp.StepStatus.OK, cp.StepStatus.FAULT


class ControllerCore(FrameIntake, FrameOutput):
    """State machine + estimator + law + limits between two sets of CAN frames.

    Parameters
    ----------
    config : ControllerConfig
        The controller's view of a scenario file (``[runtime]`` optional, defaults).
    """

    def __init__(self, config: ControllerConfig) -> None:
        if config.scenario.system != "ball":
            raise ConfigError(f"scenario.system: the controller process runs the ball robot, "
                              f"got {config.scenario.system!r}")
        self.config = config
        self.rt = config.runtime or RuntimeConfig()
        self.dt = self.rt.period_s
        self.bus = getattr(config, "bus", None) or cp.BusConfig()
        self.tx = cp.Sender(self.bus, own_node=self.bus.controller)
        self.rx = cp.Receiver(self.bus)
        self.motors = tuple(self.bus.motors)
        self.law = registry.make_law(config, self.dt)
        self.z = self.law.reset()
        self.limiter = TorqueLimiter(self.rt.torque_limit_nm, self.rt.slew_limit_nm_per_s,
                                     self.law.n_tau)
        x0 = np.asarray(self.law.reference.at(0.0), dtype=float)[:5]
        self._estimator_start = (contact_to_quat(x0), x0[:2].copy())
        self.estimator = make_estimator(config, self.rt, self.dt, *self._estimator_start)
        self._has_run = False
        if self.rt.estimator == "passthrough":
            log.warning("estimator: pass-through (gyro integrated, no filtering)")
        warm_up(self.law, config, self.rt, self.dt, x0)
        # the motor-drive family ([drives] kind, firmware_py.drives): torques, arming,
        # the drives' own frames and faults, and streams of its own (start checks)
        self.drives = make_drives(config, self)
        self.sup = Supervisor(STREAMS + self.drives.streams, self.dt, self.rt.stale_periods,
                              self.rt.e2e_reject_limit, self.rt.e2e_window_periods,
                              self.rt.overrun_limit)
        self._init_intake()
        self._init_output()
        self._fault_detail = 0
        self._setpoint_logged = ""
        self._t_run0 = 0.0
        self._last_tick: float | None = None
        self.loop = LoopStats()
        self.overruns = 0
        self.bus_errors = 0
        self.ticks = 0
        self.tau = np.zeros(self.law.n_tau)
        self.meas = np.zeros(12)
        self.diag = np.zeros(len(self.law.diag_names))
        self._n_diag = len(BALL_ROBOT_DIAG)
        self._period_law: BallRobotLaw | None = None
        self._period_args: tuple = ()
        self._tau_raw = np.empty(2)

    # -- read-only views ----------------------------------------------------------------
    @property
    def state(self) -> str:
        return self.sup.state

    @property
    def fault_reason(self) -> str | None:
        return self.sup.fault_reason

    @property
    def pending_step(self) -> tuple[int, float] | None:
        return self._pending_step

    @property
    def law_time(self) -> float:
        """Time since the law was (re)started [s]."""
        return (self._last_tick or 0.0) - self._t_run0

    # -- faults and the shell's reports -------------------------------------------------
    def _fault(self, reason: str, detail: int = 0) -> None:
        if self.sup.state not in ("fault", "estop"):
            self._fault_detail = detail
        self.sup.fault(reason)

    def _log_setpoint_state(self, state: str, t: float) -> None:
        # each change of the operator's reference once in the log (HOLDING on the bus)
        self._setpoint_logged = state
        if state == "driving":
            log.info("setpoints: driving at t = %.3f s", t)
        elif state == "braking":
            log.info("setpoints: none for %.2f s at t = %.3f s: braking to rest (holding)",
                     self._setpoints.timeout_s, t)
        else:
            log.info("setpoints: at rest, holding at t = %.3f s", t)

    def report_bus_error(self, kind: str, now: float) -> None:
        """A send failed (``"enobufs"``, ``"bus_error"``): fault, zero torque from now on."""
        self.bus_errors += 1
        self._fault(f"bus_error:{kind}")

    def report_overrun(self, overran: bool) -> None:
        """The shell's verdict on the last period."""
        if overran:
            self.overruns += 1
        self.sup.overrun(overran)

    def report_pause(self, length_s: float, now: float) -> None:
        """The loop did not run for ``length_s`` [s] beyond its period before ``now``
        (:meth:`Supervisor.paused`: not held against the sensor streams)."""
        self.sup.paused(length_s, now)

    def report_loop(self, stats: LoopStats) -> None:
        """Loop statistics for the timing frame."""
        self.loop = stats

    # -- one control period -------------------------------------------------------------
    def tick(self, now: float) -> list[can.Message]:
        """Run one period at ``now`` [s]; return the frames to send, in order."""
        last = self._last_tick
        dt = self.dt if last is None else min(max(now - last, 0.0), 10.0 * self.dt)
        self._last_tick = now
        self.ticks += 1
        sup = self.sup
        self._supervise(now)
        if not self._has_run and sup.state == "ready" \
                and getattr(self.estimator, "fault_reason", None):
            self._restart_estimator()
        self._estimate(dt, now)
        if sup.state == "armed":
            self._has_run = True
            self.z = self.law.reset()
            if self._setpoints is not None:
                self._setpoints.reset()
                self._setpoint_logged = self._setpoints.state
            self.limiter.reset()
            self._t_run0 = now
            sup.start_running()
        tau = None
        if sup.state == "running":
            try:
                tau = self._control(now)
            except Exception as exc:  # noqa: BLE001 - no error of the law may end the loop
                self._period_error("the law", exc)
        running = sup.state == "running"
        if tau is None or not running:
            tau = np.zeros(self.law.n_tau)
        if not running:
            self.limiter.reset()
        self.tau = tau
        frames = self._events
        self._events = []
        try:
            frames.extend(self.drives.torque_frames(tau.tolist(), running, now))
        except Exception as exc:  # noqa: BLE001 - a torque the drive frames cannot carry
            self._period_error("the torque frames", exc)
            running = False
            self.tau = tau = np.zeros(self.law.n_tau)
            self.limiter.reset()
            frames.extend(self.drives.torque_frames(tau.tolist(), False, now))
        # the test of :meth:`_status`, here so that a tick without status frames builds no list
        state = sup.state
        if self._setpoints is not None:
            state = self.announced_state()
        if state != self._reported_state or not now - self._last_status < self._status_period:
            frames.extend(self._status(now))
        pending = self._pending_step
        if pending is not None:
            faulted = sup.state in ("fault", "estop")
            status = _STEP_FAULT if faulted else _STEP_OK
            frames.append(self.tx.step_done(pending[0], status=status, timestamp=now))
            self._pending_step = None
        return frames

    def _period_error(self, where: str, exc: Exception) -> None:
        # an exception in the law or the encoding of its torques (a bug, or a value the
        # bus cannot carry) is a fault like a non-finite torque: zero torque from this
        # period on, the reason in the status frame and the log
        log.error("fault: %s raised %s: %s", where, type(exc).__name__, exc)
        self._fault(f"law_error:{type(exc).__name__}")

    def _restart_estimator(self) -> None:
        # The loop ticks (and the estimator predicts) from its start, before the first
        # sensor frame: a robot whose IMU comes up after the controller latches
        # estimator_covariance while it waits. Before the first run the estimator holds
        # nothing the law has used, so it starts again from the configured start once the
        # sensors are fresh. After a run it is not restarted (the robot is no longer at
        # the start): an arm is refused while its fault is latched.
        log.warning("estimator restarted: %s latched while waiting for the first sensor "
                    "frames", self.estimator.fault_reason)
        self.estimator.reset(*self._estimator_start)

    def _supervise(self, now: float) -> None:
        sup = self.sup
        before = sup.state
        self.drives.check_streams(now, before)
        stale = sup.update(now)
        state = sup.state
        if state == "fault" and before != "fault":
            reason = sup.fault_reason or ""
            if reason.startswith("sensor_stale") and stale:
                self._fault_detail = int(STREAM_FUNCTION[stale[0]])
            elif reason.startswith("e2e"):
                self._fault_detail = self._last_rejected_function
        self._events.extend(self.drives.supervise(now, before, state))

    def _estimate(self, dt: float, now: float) -> None:
        est = self.estimator
        imu = self._imu_new and self._gyro is not None and self._accel is not None
        if imu and type(est) is ShellEstimator:
            est.predict_update_imu(dt, self._gyro, self._accel, now)   # one kernel call
        else:
            est.predict(dt)
            if imu:
                est.update_imu(self._gyro, self._accel, now)
        if self._enc_new:
            est.update_encoders(self._q, self._dq, now)
        if self._fixes:
            take_fixes(est, self._fixes, now)
        self._imu_new = False
        self._enc_new = False

    def _control(self, now: float) -> np.ndarray | None:
        # None: a fault was raised, the tick sends zero torque. The law's measured state
        # (x, omega, q, dq) comes straight from the estimator, without the full snapshot
        # of ``estimate()`` (covariance, biases, health record), which the law never reads.
        law = self.law
        est = self.estimator
        if type(law) is BallRobotLaw and type(est) is ShellEstimator and self._setpoints is None:
            return self._control_ball_robot(now, law, est)
        meas = self.meas
        reason = est.measured_state(meas)
        if reason is not None:
            self._fault(reason)
            return None
        # NaN and inf propagate into the sum (a plain sum: numpy's costs microseconds)
        if not math.isfinite(sum(meas.tolist())):
            self._fault("estimator_nonfinite")
            return None
        gen = self._setpoints
        if gen is not None:
            gen.advance(now - self._t_run0)
            if gen.state != self._setpoint_logged:
                self._log_setpoint_state(gen.state, now - self._t_run0)
        tau_raw, z_new, diag = law.step(now - self._t_run0, meas, self.z)
        self.diag = diag
        if self._law_fault(tau_raw, diag):
            return None
        self.z = z_new
        return self.limiter.apply(tau_raw, self.dt)

    def _law_fault(self, tau_raw: np.ndarray, diag: np.ndarray) -> bool:
        # the law's fault code (diag[0]) and a non-finite torque, in this order
        code = int(diag[0])
        if code in (FAULT_SINGULAR_GAIN, FAULT_CHART):
            self._fault(f"singularity:{fault_reason(code)}")
            return True
        # a plain sum adds in the order np.sum does below 8 elements, at a fraction of the cost
        if code == FAULT_NONFINITE or not math.isfinite(sum(np.asarray(tau_raw).tolist())):
            self._fault("law_nonfinite")
            return True
        if code != 0:
            self._fault(f"law_fault:{fault_reason(code)}")
            return True
        return False

    def _control_ball_robot(self, now: float, law: BallRobotLaw,
                            est: ShellEstimator) -> np.ndarray | None:
        # the shell EKF and the ball_robot law without live setpoints: the steps of the
        # general path above in one compiled call (runtime.period), the faults as there
        reason = est.fault_reason
        if reason is not None:
            self._fault(reason)
            return None
        if law is not self._period_law:
            # the law's constant data, gathered once per law object
            self._period_law = law
            self._period_args = (law.pv, law.gv, law.bkind, law.border, law.nb, law.bparam,
                                 law.adaptive, law.dt, law.rkind, law.rp, law.rtab)
        tau_raw = self._tau_raw                # scratch: read only by the fault check below
        z_new = np.empty(law.n_state)
        diag = np.empty(self._n_diag)
        tau = np.empty(2)
        lim = self.limiter
        stage = ball_robot_period(est.ekf.nominal, est.q, est.dq, self.meas, now - self._t_run0,
                                  self.z, *self._period_args, tau_raw, z_new, diag, lim.prev,
                                  lim.slew * self.dt, lim.tau_max, tau)
        if stage == STAGE_MEASURED:
            self._fault("estimator_nonfinite")
            return None
        self.diag = diag
        if stage != STAGE_LIMITED and self._law_fault(tau_raw, diag):
            return None
        self.z = z_new
        return tau
