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

The core is a composition of parts, each with its own state: the intake
(:mod:`firmware_py.runtime.intake`: the routed receive, the per-type handlers and the
period's samples), the status/setpoint reporter (:mod:`firmware_py.runtime.output`), the
supervisor (:mod:`firmware_py.runtime.supervisor`), the estimator
(:mod:`firmware_py.runtime.build`), the drive family (:mod:`firmware_py.drives`) and the
law with its period step (:func:`firmware_py.control.interface.period_step`: the law's
own when it builds one, e.g. the ``ball_robot`` law's compiled period). This module
holds the state machine's side of a period and the operator's commands.
"""

from __future__ import annotations

import logging
from typing import Any

import can
import numpy as np

import can_protocol as cp
from can_protocol.secoc.node import SecureNode
from firmware_py.config.controller import ControllerConfig
from firmware_py.config.drives import DrivesConfig
from firmware_py.config.runtime import RuntimeConfig
from firmware_py.config.typed import ConfigError
from firmware_py.control import registry
from firmware_py.control.interface import PeriodStep, period_step
from firmware_py.drives import family_class, make_drives
from firmware_py.model.kinematics import contact_to_quat
from firmware_py.runtime.auth import ControllerAuth
from firmware_py.runtime.build import make_estimator, warm_up
from firmware_py.runtime.intake import STREAM_FUNCTION, STREAMS, FrameIntake, receive_filters
from firmware_py.runtime.limits import TorqueLimiter
from firmware_py.runtime.output import StatusReporter, reason_code
from firmware_py.runtime.stats import LoopStats
from firmware_py.runtime.supervisor import Supervisor

__all__ = ["ControllerCore", "STREAMS", "reason_code", "receive_filters"]

log = logging.getLogger(__name__)

# enum members of every tick, looked up once (``cp.StepStatus.OK`` is a descriptor
# call in Python 3.11)
_STEP_OK, _STEP_FAULT = cp.StepStatus.OK, cp.StepStatus.FAULT


class ControllerCore:
    """State machine + estimator + law + limits between two sets of CAN frames.

    Parameters
    ----------
    config : ControllerConfig
        The controller's view of a scenario file (``[runtime]`` optional, defaults).

    Frames come in through :attr:`handle` / :attr:`handle_all` (the intake's routed
    receive, bound here so that a frame costs one call) and go out of :meth:`tick`. The
    drive family calls back only what :class:`firmware_py.drives.base.DriveHost` names:
    :attr:`state`, :attr:`joint_sample`, :meth:`drive_fault`, :meth:`stream_fresh` and
    :meth:`contract_sender`.
    """

    def __init__(self, config: ControllerConfig, auth: SecureNode | None = None) -> None:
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
        law = registry.make_law(config, self.dt)
        self.limiter = TorqueLimiter(self.rt.torque_limit_nm, self.rt.slew_limit_nm_per_s,
                                     law.n_tau)
        x0 = np.asarray(law.reference.at(0.0), dtype=float)[:5]
        self._estimator_start = (contact_to_quat(x0), x0[:2].copy())
        self.estimator = make_estimator(config, self.rt, self.dt, *self._estimator_start)
        self._has_run = False
        if self.rt.estimator == "passthrough":
            log.warning("estimator: pass-through (gyro integrated, no filtering)")
        warm_up(law, config, self.rt, self.dt, x0)
        # the motor-drive family ([drives] kind, firmware_py.drives): torques, arming,
        # the drives' own frames and faults, and streams of its own (start checks); built
        # after the intake, whose joint_sample it binds
        family = family_class((getattr(config, "drives", None) or DrivesConfig()).kind)
        self.sup = Supervisor(STREAMS + family.streams, self.dt, self.rt.stale_periods,
                              self.rt.e2e_reject_limit, self.rt.e2e_window_periods,
                              self.rt.overrun_limit)
        self.reporter = StatusReporter(self.rt.status_period_s, self.tx, self.rx, self.sup,
                                       self.bus.controller, getattr(law, "setpoints", None),
                                       self.estimator)
        self.intake = FrameIntake(self.bus, self.rx, self.sup, self._fault,
                                  self._command, self._estop, self.reporter.handlers())
        intake = self.intake
        self.joint_sample = intake.joint_sample
        self.drives = make_drives(config, self)
        # the secure node's admission goes into the intake's routes (verify and decode in
        # one call per frame); what it reports is acted on after each frame or batch
        intake.connect(self.drives, gate=auth)
        self.handle = intake.handle
        self.handle_all = intake.handle_all
        self.step_of = intake.step_of
        #: the authenticated bus's receive and send paths (None: authentication off)
        self.auth: ControllerAuth | None = None
        if auth is not None:
            self.auth = ControllerAuth(auth, self.sup.rejected, self._fault)
            self.handle = self.auth.receive(intake.handle)
            self.handle_all = self.auth.receive_all(intake.handle_all)
            intake.strict_steps = True
            if self.bus.fd:
                self.step_of = self._secured_step_of
            if not family.checks_mac:
                # the contract's frames stay authenticated; the drives' own cannot be
                log.warning("authentication: the %s drives cannot check a MAC: their frames "
                            "are outside authentication (docs/drives.md, the trust "
                            "boundary)", family.__name__)
        # commands to the drives queued between ticks; the next tick sends them first
        self._events: list[can.Message] = []
        self._last_tick: float | None = None
        self.loop = LoopStats()
        self.overruns = 0
        self.bus_errors = 0
        self.ticks = 0
        self.tau = np.zeros(law.n_tau)
        self.meas = np.zeros(12)
        self._law = law
        self._period: PeriodStep = self._period_step(law)
        self._run_period = self._period.run

    # -- the law and its period step ----------------------------------------------------
    @property
    def law(self) -> Any:
        """The law (``[law] kind``); setting another one builds its period step, which
        continues from the current law state."""
        return self._law

    @law.setter
    def law(self, law: Any) -> None:
        z = self._period.z
        self._law = law
        self.reporter.setpoints = getattr(law, "setpoints", None)
        self._period = self._period_step(law)
        self._period.z = z
        self._run_period = self._period.run

    def _period_step(self, law: Any) -> PeriodStep:
        rep = self.reporter
        advance = rep.advance if rep.setpoints is not None else None
        return period_step(law, self.estimator, self.limiter, self.dt, self.meas,
                           self._fault, advance)

    @property
    def diag(self) -> np.ndarray:
        """The law's diagnostics of the last step (``law.diag_names``)."""
        return self._period.diag

    @property
    def z(self) -> np.ndarray:
        """The law's state."""
        return self._period.z

    # -- read-only views ----------------------------------------------------------------
    @property
    def state(self) -> str:
        return self.sup.state

    @property
    def fault_reason(self) -> str | None:
        return self.sup.fault_reason

    @property
    def pending_step(self) -> tuple[int, float] | None:
        return self.intake.pending_step

    def _secured_step_of(self, msg: can.Message) -> tuple[int, float] | None:
        # CAN FD: the step frame carries its trailer; its time is read before it is
        # verified (the bench's sync may be among the frames the step delivers), and the
        # step is served only once the intake took it (LockstepServer)
        data = msg.data
        if len(data) <= 8:
            return None
        return self.intake.step_of(msg, data[:8])

    @property
    def step_frame_id(self) -> int:
        """Identifier of the bench's lock-step frame."""
        return self.intake.step_frame_id

    @property
    def law_time(self) -> float:
        """Time since the law was (re)started [s]."""
        return (self._last_tick or 0.0) - self.reporter.run_start

    def announced_state(self) -> str:
        """The state the status frame carries (``holding`` on setpoints with none live)."""
        return self.reporter.announced_state()

    # -- faults, commands and the shell's reports ---------------------------------------
    def _fault(self, reason: str, detail: int = 0) -> None:
        if self.sup.state not in ("fault", "estop"):
            self.reporter.fault_detail = detail
        self.sup.fault(reason)

    def drive_fault(self, reason: str, node: int) -> None:
        """A fault named by the drive family (zero torque from the next tick)."""
        self._fault(reason, detail=node)

    def stream_fresh(self, stream: str, now: float) -> None:
        """One of the drive family's own supervisor streams, fresh at ``now`` [s]."""
        self.sup.last_seen[stream] = now

    def contract_sender(self) -> cp.Sender:
        """The core's sender of the sphere contract (its alive counters are the core's)."""
        return self.tx

    def _command(self, command: cp.ArmCommand, now: float) -> None:
        # an operator's ArmCmd: the state machine at once, the drives' frames next tick
        sup = self.sup
        if command == cp.ArmCommand.ARM:
            latched = getattr(self.estimator, "fault_reason", None)
            if latched and sup.state != "estop":
                # arming would fault on the first running tick: say so now instead
                log.warning("arm refused: estimator fault %s latched (restart the "
                            "controller to re-initialise the estimator)", latched)
            elif self.drives.may_arm(now) and sup.arm(now):
                self._events.extend(self.drives.command(command, now))
        elif command == cp.ArmCommand.DISARM:
            sup.disarm()
            self._events.extend(self.drives.command(command, now))
        elif command == cp.ArmCommand.CLEAR_FAULT:
            if sup.state == "fault":
                sup.disarm()
        elif command == cp.ArmCommand.RELEASE_ESTOP:
            sup.release()
            self._events.extend(self.drives.command(command, now))

    def _estop(self, now: float) -> None:
        self.sup.estop()
        self._events.extend(self.drives.estop_frames(now))

    def report_bus_error(self, kind: str, now: float) -> None:
        """A send failed (``"enobufs"``, ``"bus_error"``): fault, zero torque from now on."""
        self.bus_errors += 1
        self._fault(f"bus_error:{kind}")
        if self.auth is not None:
            self.auth.bus_off()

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

    # -- frames besides the period's ----------------------------------------------------
    def hello_frames(self, now: float) -> list[can.Message]:
        """Status frames sent before the first lock-step step, so that the bench knows
        the controller is listening (they do not change the state or the torques)."""
        frames = self.reporter.hello(now, self.loop, self.overruns)
        if self.auth is not None:
            frames = self.auth.outgoing(frames, now, period_end=False)
        return frames

    def shutdown_frames(self, now: float) -> list[can.Message]:
        """Frames for a clean exit: zero torque (IDLE) and disarm the drives."""
        self.sup.disarm()
        frames = self.drives.shutdown_frames(now)
        if self.auth is not None:
            frames = self.auth.outgoing(frames, now, period_end=False)
            frames += self.auth.node.flush(now)
        return frames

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
        self.intake.feed(self.estimator, dt, now)
        rep = self.reporter
        if sup.state == "armed":
            self._has_run = True
            self._period.reset()
            rep.start(now)
            self.limiter.reset()
            sup.start_running()
        tau = None
        if sup.state == "running":
            try:
                tau = self._run_period(now - rep.run_start)
            except Exception as exc:  # noqa: BLE001 - no error of the law may end the loop
                self._period_error("the law", exc)
        running = sup.state == "running"
        n_tau = self._law.n_tau
        if tau is None or not running:
            tau = np.zeros(n_tau)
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
            self.tau = tau = np.zeros(n_tau)
            self.limiter.reset()
            frames.extend(self.drives.torque_frames(tau.tolist(), False, now))
        if rep.due(now):
            frames.extend(rep.status(now, self.loop, self.overruns))
        intake = self.intake
        pending = intake.pending_step
        if pending is not None:
            faulted = sup.state in ("fault", "estop")
            status = _STEP_FAULT if faulted else _STEP_OK
            frames.append(self.tx.step_done(pending[0], status=status, timestamp=now))
            intake.pending_step = None
        if self.auth is not None:
            frames = self.auth.outgoing(frames, now, period_end=True)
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
                self.reporter.fault_detail = int(STREAM_FUNCTION[stale[0]])
            elif reason.startswith("e2e"):
                self.reporter.fault_detail = self.intake.last_rejected_function
        self._events.extend(self.drives.supervise(now, before, state))
