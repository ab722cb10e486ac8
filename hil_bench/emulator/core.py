"""The emulator core: the true robot behind a CAN interface, no clock, no bus.

:class:`EmulatorCore` is its parts: the plant and its time integration
(:class:`~hil_bench.emulator.integration.PlantIntegrator`), the drives of the scenario's
family (:class:`~hil_bench.emulator.drives.EmulatedDrives`, from the family's registry
entry, :mod:`can_protocol.families`), the shell IMU
(:class:`~hil_bench.emulator.imu_frames.ImuFrames`), the bench's localizer
(:class:`~hil_bench.emulator.localizer.LocalizerModel`) and the fault injector
(:class:`~hil_bench.emulator.faults.FaultInjector`), which every outgoing frame passes.
:meth:`EmulatorCore.advance` integrates to a time and returns the frames due on the way
(IMU, the drives' encoders and status, position fixes) in order;
:meth:`EmulatorCore.handle` takes the controller's frames (the drives' own, and the
contract's status and step-done frames).

The robot is held at its initial state until every drive is in closed loop (as a robot is
held on its stand before it is enabled); plant time starts at that instant, which is what
the offline simulation calls t = 0.
"""

from __future__ import annotations

import logging
import math
from typing import Any

import can
import numpy as np

import can_protocol as cp
from can_protocol import families
from can_protocol.secoc.node import SecureNode
from firmware_py.config.runtime import RuntimeConfig
from firmware_py.config.sensors import ImuSpec
from firmware_py.config.typed import ConfigError
from hil_bench.emulator.config import FaultsConfig
from hil_bench.emulator.drives import EmulatedDrives
from hil_bench.emulator.faults import FaultInjector
from hil_bench.emulator.imu_frames import ImuFrames
from hil_bench.emulator.initial import initial_plant_state
from hil_bench.emulator.integration import EPS, PlantIntegrator
from hil_bench.emulator.localizer import LocalizerModel
from hil_bench.plant.ball import BallPlant

__all__ = ["EmulatorCore", "drives_class"]

log = logging.getLogger(__name__)

_FIX_AGE_MAX = 0.254       # the PositionFix frame's Age tops out at 254 ms [s]


def drives_class(scenario: Any) -> type[EmulatedDrives]:
    """The emulated drives of the scenario's ``[drives]`` family (``sphere`` without one);
    a ConfigError naming ``drives.kind`` for a family that is not known."""
    drives = getattr(scenario, "drives", None)
    kind = drives.kind if drives is not None else "sphere"
    try:
        return families.entry(kind).load("emulator")
    except families.UnknownFamily as exc:
        raise ConfigError(f"drives.kind: {exc}") from None


class EmulatorCore:
    """The emulated robot: plant, drives, sensors, localizer, fault injection.

    Parameters
    ----------
    scenario : hil_bench.scenario.Scenario
        ``[plant]`` true robot, ``[imu]``/``[encoders]`` sensors, ``[drives]`` and the
        family's tables (``[motors]`` for the native drives), ``[faults]``,
        ``[runtime] rate_hz`` (the lock-step period), ``[sim] plant_hz``.
    y0 : (13,) initial plant state (default: :func:`initial_plant_state`, the scenario's
        start at rest).
    noise : sensor noise and bias on (quantisation and clipping always).
    seed : seed of the sensor models.
    faults : overrides the scenario's ``[faults]`` (e.g. from the command line).
    auto_arm : act as the operator: arm the controller once it reports READY.
    auth : the authenticated bus (the bench's roles: motor controllers, IMU, localizer,
        bench), or None. The motor controllers check the controller's stream
        authenticator: one that fails stops them (zero torque, disarmed).
    """

    #: the roles the emulator plays on an authenticated bus
    AUTH_ROLES = ("Bench", "MotorCtrl0", "MotorCtrl1", "Imu", "Localizer")

    def __init__(self, scenario: Any, *, y0: np.ndarray | None = None, noise: bool = True,
                 seed: int = 1, faults: FaultsConfig | None = None,
                 auto_arm: bool = True, auth: SecureNode | None = None) -> None:
        if scenario.system != "ball":
            raise ConfigError(f"scenario.system: the emulator emulates the ball robot, "
                              f"got {scenario.system!r}")
        self.scenario = scenario
        self.runtime = getattr(scenario, "runtime", None) or RuntimeConfig()
        self.period_s = self.runtime.period_s
        self.bus = getattr(scenario, "bus", None) or cp.BusConfig()
        self.tx = cp.Sender(self.bus, own_node=self.bus.bench)
        self.rx = cp.Receiver(self.bus)
        self.faults = FaultInjector(faults if faults is not None
                                    else getattr(scenario, "faults", None), self.bus)
        self._faults_on = bool(self.faults.events)
        self.commands = 0
        self.rejected = 0
        self.drives = drives_class(scenario)(scenario, self, noise=noise, seed=seed + 1)
        self.integrator = PlantIntegrator(
            scenario, initial_plant_state(scenario) if y0 is None else y0, self.drives)
        self.plant: BallPlant = self.integrator.plant
        self.y0 = self.plant.y.copy()
        params = scenario.plant.params
        self.imu = ImuFrames(getattr(scenario, "imu", None) or ImuSpec(), R=params.R,
                             g=params.g, seed=seed, noise=noise, tx=self.tx, emit=self.emit,
                             scratch=self.integrator.scratch)
        loc_cfg = getattr(scenario, "localizer_sim", None)
        self.localizer = LocalizerModel(loc_cfg) if loc_cfg is not None else None
        self.fixes_sent = 0
        # (capture time, send time, error vs the truth [m], outlier) of every fix sent
        self.fix_log: list[tuple[float, float, float, bool]] = []
        self.auto_arm = auto_arm
        self._n_enc = 0
        self._n_status = 0
        self.controller_state: cp.ControllerState | None = None
        self.controller_fault: cp.FaultReason | None = None
        self.step_done: int | None = None
        self._arm_sent = False
        # the drives' calls of every period, bound once
        self._raw = self.drives.raw_handler()
        # a family without the period hooks costs no call per period
        cls = type(self.drives)
        self._before = (self.drives.before_advance
                        if cls.before_advance is not EmulatedDrives.before_advance else None)
        self._after = (self.drives.after_advance
                       if cls.after_advance is not EmulatedDrives.after_advance else None)
        self._encoder_frames = self.drives.encoder_frames
        self._status_frames = self.drives.status_frames
        # the routed receive (can_protocol.routing), as the controller's: per id the
        # stream's accepting decoder and the handler, bound once
        self.router = cp.Router(self.rx, {cp.ControllerStatus: self._take_controller_status,
                                          cp.StepDone: self._take_step_done,
                                          **self.drives.contract_handlers()},
                                self._rejected_frame)
        self._route = self.router.handle
        self.auth = auth
        self._auth_restart = auth is not None
        #: (time, reason) of each stop the authentication caused
        self.auth_stops: list[tuple[float, str]] = []
        if self._raw is None and auth is None:
            # no framing of the family's own: a frame costs the router's call alone
            self.handle = self._route

    # -- state for reports and tests ------------------------------------------------------
    @property
    def t(self) -> float:
        """The emulator's time [s]."""
        return self.integrator.t

    @t.setter
    def t(self, value: float) -> None:
        self.integrator.t = value

    @property
    def t_release(self) -> float | None:
        """When the robot was released (None while held) [s]."""
        return self.integrator.t_release

    @property
    def h(self) -> float:
        """The plant's integration step [s]."""
        return self.integrator.h

    @property
    def plant_y(self) -> np.ndarray:
        """The plant's state (13,), live."""
        return self.plant.y

    @property
    def true_state(self) -> np.ndarray:
        """Plant state (13,) ``[u_b, v_b, quat(4), omega(3), q(2), dq(2)]``."""
        return self.plant.y.copy()

    @property
    def plant_time(self) -> float:
        """Time since the robot was released (0 while held) [s]."""
        return self.plant.t

    @property
    def applied_torque(self) -> np.ndarray:
        """Torques the drives apply now (2,) [N m]."""
        return np.array([d.applied() for d in self.drives.models])

    # -- what the drives may call (hil_bench.emulator.drives.EmulatorHost) ----------------
    def silent(self, now: float) -> bool:
        """Whether the bench's ``stop_answering`` fault acts at ``now``."""
        return self._faults_on and self.faults.silent(now)

    def command_taken(self) -> None:
        """Count one torque command taken by a drive."""
        self.commands += 1

    def maybe_release(self, now: float) -> None:
        """Release the robot at ``now`` if every drive is in closed loop (once)."""
        if self.integrator.t_release is None and all(
                d.state == "closed_loop" for d in self.drives.models):
            self.integrator.t_release = now
            log.info("robot released at t=%.4f s", now)

    def emit(self, out: list[can.Message], stream: str, msg: can.Message, t: float) -> None:
        """Append ``msg`` to ``out`` through the fault injector (which may drop or delay
        it)."""
        if not self._faults_on:
            out.append(msg)
            return
        sent = self.faults.process(stream, msg, t)
        if sent is not None:
            out.append(sent)

    def contract_sender(self) -> cp.Sender:
        """The emulator's sender of the sphere contract."""
        return self.tx

    # -- inputs ---------------------------------------------------------------------------
    def handle(self, msg: can.Message, now: float) -> None:
        """Take one frame from the bus at ``now`` [s]: the drive family's own framing
        first, then the contract's routed receive."""
        auth = self.auth
        if auth is not None:
            plain = auth.admit(msg)
            if auth.events:
                self._auth_events(now)
            if plain is None:
                return
            msg = plain
        if self._raw is not None and self._raw(msg, now):
            return
        self._route(msg, now)

    def _auth_events(self, now: float) -> None:
        for event in self.auth.drain():
            if not event.synced:
                continue
            if event.message == "AuthWindow_Controller":
                # the torques already applied came from frames that did not verify: the
                # motor controllers stop (as a drive's own watchdog would, at once)
                reason = f"controller window {event.status.value}"
                log.error("authentication: %s (%d frames): drives stopped", reason,
                          event.frames)
                self.auth_stops.append((now, reason))
                for model in self.drives.models:
                    stop = getattr(model, "disarm", None)
                    if stop is not None:
                        stop()
            else:
                log.warning("authentication: %s from %s refused (%s)", event.message,
                            event.sender, event.status.value)

    def outgoing(self, frames: list[can.Message], now: float,
                 period_end: bool = True) -> list[can.Message]:
        """``frames`` as they go on the bus: on an authenticated bus secured, the syncs
        first when the bench starts, the authenticators when ``period_end`` closes a
        window; otherwise unchanged."""
        auth = self.auth
        if auth is None:
            return frames
        out = auth.start(now) if self._auth_restart else []
        self._auth_restart = False
        out += auth.protect(frames)
        if period_end:
            out += auth.end_period(now)
        return out

    def _rejected_frame(self, exc: cp.FrameRejected, now: float) -> None:
        self.rejected += 1
        log.debug("emulator rejected %s", exc)

    def _take_controller_status(self, value: cp.ControllerStatus, now: float) -> None:
        self.controller_state = value.state
        self.controller_fault = value.fault_reason

    def _take_step_done(self, value: cp.StepDone, now: float) -> None:
        self.step_done = value.step_index

    # -- outputs --------------------------------------------------------------------------
    def operator_frames(self, now: float) -> list[can.Message]:
        """The operator's arm command, once, when the controller has reported READY."""
        if (self.auto_arm and not self._arm_sent
                and self.controller_state == cp.ControllerState.READY):
            self._arm_sent = True
            return [self.tx.arm_cmd(self.bus.controller, cp.ArmCommand.ARM, timestamp=now)]
        return []

    def step_frame(self, k: int, t_k: float) -> can.Message:
        """Lock-step frame of step ``k`` at virtual time ``t_k`` [s]."""
        return self.tx.step(k, int(round(t_k * 1e6)), timestamp=t_k)

    def advance(self, now: float) -> list[can.Message]:
        """Integrate to ``now`` [s]; return the frames due by then, in order."""
        before = self._before
        out = before(now) if before is not None else []
        imu = self.imu
        imu_period = imu.period
        enc_period = self.drives.encoder_period
        status_period = self.drives.status_period
        localizer = self.localizer
        integrator = self.integrator
        integrate = integrator.integrate
        inf = math.inf
        while True:
            t_imu = imu.n * imu_period
            t_enc = self._n_enc * enc_period
            t_st = self._n_status * status_period
            t_loc = localizer.next_event() if localizer is not None else inf
            # min(t_imu, t_enc, t_st, t_loc) without the call, as min() compares: a NaN
            # time (0 * inf, a stream that never sends) is passed over
            t_next = t_imu
            if t_enc < t_next:
                t_next = t_enc
            if t_st < t_next:
                t_next = t_st
            if t_loc < t_next:
                t_next = t_loc
            if t_next > now + EPS:
                break
            integrate(t_next)
            if t_imu <= t_next + EPS:
                imu.frames(t_next, self.plant, integrator.tau,
                           integrator.t_release is not None, self._faults_on, out)
            if t_enc <= t_next + EPS:
                self._n_enc += 1
                self._encoder_frames(t_next, out)
            if t_st <= t_next + EPS:
                self._n_status += 1
                self._status_frames(t_next, out)
            if t_loc <= t_next + EPS:
                self._fix_frames(t_next, out)
        t = integrator.t
        if t < now - EPS:
            integrate(now)
        elif t < now:
            integrator.t = now    # what integrate does with a span shorter than EPS
        if self._faults_on:
            out.extend(self.faults.due(now))
        after = self._after
        if after is not None:
            after(now)
        return out

    def _fix_frames(self, t: float, out: list[can.Message]) -> None:
        for fix in self.localizer.step(t, self.plant.y[0:2]):
            if fix.age > _FIX_AGE_MAX + EPS:
                continue
            try:
                msg = self.tx.position_fix(fix.x, fix.y, fix.std, fix.age, timestamp=t)
            except cp.EncodeError:        # outside the frame's +-16.383 m
                continue
            self.fixes_sent += 1
            self.fix_log.append((fix.t_capture, t, fix.error, fix.outlier))
            self.emit(out, "localizer", msg, t)
