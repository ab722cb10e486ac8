"""The emulator core: the true robot behind a CAN interface, no clock, no bus.

:meth:`EmulatorCore.advance` integrates the independently derived ball plant
(``hil_bench.plant.ball``, eq. 2 by Newton-Euler, with the scenario's TRUE parameters,
disturbance and rolling resistance) in RK4 steps of ``1 / [sim] plant_hz`` with the
torques the two emulated motor drives deliver (lag, delay, clamp, watchdog:
:mod:`hil_bench.emulator.motors`), and returns the frames due on the way: IMU gyro and
accelerometer at the IMU's own rate, encoders at theirs (sensor models of
:mod:`hil_bench.emulator.sensors`: noise, bias, quantisation), motor status/heartbeat.
Outgoing frames pass the fault injector. :meth:`EmulatorCore.handle` takes torque
commands, arm/disarm/E-stop and the controller's status and step-done frames.

The robot is held at its initial state until both drives are armed (as a robot is held
on its stand before it is enabled); plant time starts at that instant, which is what
the offline simulation calls t = 0.
"""

from __future__ import annotations

import logging
import math

import can
import numpy as np

import can_protocol as cp
from firmware_py.config.runtime import RuntimeConfig
from firmware_py.config.sensors import EncoderSpec, ImuSpec
from firmware_py.config.typed import ConfigError
from hil_bench.emulator.config import FaultsConfig, MotorsConfig
from hil_bench.emulator.faults import FaultInjector
from hil_bench.emulator.fine_steps import fine_steps
from hil_bench.emulator.frame_values import encoder_values, imu_values
from hil_bench.emulator.initial import initial_plant_state
from hil_bench.emulator.localizer import LocalizerModel
from hil_bench.emulator.motors import MotorDrive
from hil_bench.emulator.sensors import EncoderModel, ImuModel
from hil_bench.plant.ball import BallPlant

__all__ = ["EmulatorCore", "MOTOR_STATE", "MOTOR_FAULT", "receive_filters"]

log = logging.getLogger(__name__)

MOTOR_STATE = {"idle": cp.MotorState.DISARMED, "closed_loop": cp.MotorState.ARMED,
               "fault": cp.MotorState.FAULT, "estop": cp.MotorState.ESTOP}
MOTOR_FAULT = {"none": cp.MotorFault.NONE, "watchdog": cp.MotorFault.WATCHDOG,
               "estop": cp.MotorFault.ESTOP, "overtorque": cp.MotorFault.OTHER}
_TORQUE = cp.TorqueMode.TORQUE   # looked up once: per command, an enum access is a call
_EPS = 1e-9
_TORQUE_CONSTANT = 0.1     # N m / A, for the reported q-axis current
_BUS_VOLTAGE = 24.0        # V
# the frames' ranges the readings are clipped to: gyro [rad/s], accel [m/s^2], encoder
# angle [rad] and rate [rad/s]
_LIMITS = np.array([15.99, 156.8, 12.5, 60.0])


def receive_filters(bus: cp.BusConfig) -> list[dict[str, int]]:
    """python-can ``can_filters`` for exactly the frames the emulated robot consumes."""
    F = cp.Function
    wanted = [(F.TORQUE_CMD, n) for n in bus.motors] + [(F.ARM_CMD, n) for n in bus.motors]
    wanted += [(F.ESTOP, bus.controller), (F.ESTOP, bus.bench),
               (F.CONTROLLER_STATUS, bus.controller), (F.STEP_DONE, bus.controller)]
    ids = sorted({cp.frame_id(bus, f, n) for f, n in wanted})
    return [{"can_id": i, "can_mask": 0x7FF, "extended": False} for i in ids]


def _clip(x: float, limit: float) -> float:
    return limit if x > limit else -limit if x < -limit else x



class EmulatorCore:
    """The emulated robot: plant, drives, sensors, fault injection.

    Parameters
    ----------
    scenario : hil_bench.scenario.Scenario
        ``[plant]`` true robot, ``[imu]``/``[encoders]`` sensors, ``[motors]``,
        ``[faults]``, ``[runtime] rate_hz`` (the lock-step period), ``[sim] plant_hz``.
    y0 : (13,) initial plant state (default: :func:`initial_plant_state`, the scenario's
        start at rest).
    noise : sensor noise and bias on (quantisation and clipping always).
    seed : seed of the sensor models.
    faults : overrides the scenario's ``[faults]`` (e.g. from the command line).
    auto_arm : act as the operator: arm the controller once it reports READY.
    """

    def __init__(self, scenario, *, y0: np.ndarray | None = None, noise: bool = True,
                 seed: int = 1, faults: FaultsConfig | None = None,
                 auto_arm: bool = True) -> None:
        if scenario.system != "ball":
            raise ConfigError(f"scenario.system: the emulator emulates the ball robot, "
                              f"got {scenario.system!r}")
        self.scenario = scenario
        self.runtime = getattr(scenario, "runtime", None) or RuntimeConfig()
        self.period_s = self.runtime.period_s
        self.motors_cfg = getattr(scenario, "motors", None) or MotorsConfig()
        self.bus = getattr(scenario, "bus", None) or cp.BusConfig()
        imu_spec = getattr(scenario, "imu", None) or ImuSpec()
        enc_spec = getattr(scenario, "encoders", None) or EncoderSpec()
        params = scenario.plant.params
        if y0 is None:
            y0 = initial_plant_state(scenario)
        self.plant = BallPlant(params, scenario.plant.effects, y0=y0)
        self.y0 = self.plant.y.copy()
        # compile the plant kernels now: the first call would otherwise stall the
        # real-time loop at the release for the length of a JIT compilation
        scratch = BallPlant(params, scenario.plant.effects, y0=self.y0)
        scratch.advance(1e-4, np.zeros(2), dt=1e-4)
        scratch.accel(np.zeros(2))
        self.h = 1.0 / scenario.sim.plant_hz
        self.drives = [MotorDrive(self.motors_cfg) for _ in self.bus.motors]
        self._held = self.motors_cfg.lag_s == 0.0 and self.motors_cfg.delay_s == 0.0
        self.nodes = tuple(self.bus.motors)
        self._drive_of = dict(zip(self.nodes, self.drives, strict=True))
        self.imu = ImuModel(imu_spec, R=params.R, g=params.g, seed=seed, noise=noise)
        self.enc = EncoderModel(enc_spec, seed=seed + 1, noise=noise)
        self.imu_period = 1.0 / imu_spec.rate_hz
        self.enc_period = 1.0 / enc_spec.rate_hz
        self.has_mag = bool(imu_spec.magnetometer)
        loc_cfg = getattr(scenario, "localizer_sim", None)
        self.localizer = LocalizerModel(loc_cfg) if loc_cfg is not None else None
        self.fixes_sent = 0
        # (capture time, send time, error vs the truth [m], outlier) of every fix sent
        self.fix_log: list[tuple[float, float, float, bool]] = []
        self.tx = cp.Sender(self.bus, own_node=self.bus.bench)
        self.rx = cp.Receiver(self.bus)
        self._decode = self.rx.decode
        self.faults = FaultInjector(faults if faults is not None
                                    else getattr(scenario, "faults", None), self.bus)
        self.auto_arm = auto_arm
        self.t = 0.0
        self.t_release: float | None = None
        self._n_imu = 0
        self._n_enc = 0
        self._n_status = 0
        self._tau = np.zeros(len(self.drives))
        # the drives' state for the compiled fine steps (hil_bench.emulator.fine_steps)
        # rows: torque, command, in closed loop (1.0), clamp, factor to the joint torque
        self._fs_drv = np.zeros((5, len(self.drives)))
        self._fs_drv[3] = self.motors_cfg.torque_limit_nm
        self._fs_drv[4] = 1.0
        self._fs_rows = tuple(self._fs_drv)          # the rows as 1-d views
        self._fs_par = np.array([self.h, self.motors_cfg.lag_s])
        self._fs_drives: list | None = None      # the drive list _fs_native was decided for
        self._fs_native = False
        # compiled now for the same reason as the plant's kernels
        fine_steps(scratch.y, 0.0, 1e-4, True, 0.0, 0.0, self._fs_drv, self._fs_par,
                   np.zeros(len(self.drives)), scratch.pv, scratch.ext, scratch.dist)
        # the sensor models' output buffers (the frames take plain floats from them)
        self._imu_reading = np.empty(9)
        self._enc_values = np.empty(4)
        # the encoder model's constants of every sample (the spec's angle step is a
        # property computed on each read)
        spec = self.enc.spec
        self._enc_args = (self.enc.noise and spec.rate_noise_std > 0.0, spec.angle_lsb,
                          spec.rate_noise_std, spec.rate_range)
        # the sample kernels compiled now too, on scratch buffers without a draw
        imu, enc = self.imu, self.enc
        imu_values(scratch.y, 0.0, np.zeros(2), scratch.pv, scratch.ext, scratch.dist, True,
                   imu._geom, imu._par, imu._no_draws, False, imu._has_mag, np.zeros(6),
                   _LIMITS, np.empty(9))
        encoder_values(scratch.y, enc._no_draws, False, enc.spec.angle_lsb,
                       enc.spec.rate_noise_std, enc.spec.rate_range, _LIMITS, np.empty(4))
        self._zero3 = np.zeros(3)
        self.controller_state: cp.ControllerState | None = None
        self.controller_fault: cp.FaultReason | None = None
        self.step_done: int | None = None
        self._arm_sent = False
        self.commands = 0
        self.rejected = 0
        dispatcher = cp.Dispatcher({cp.TorqueCmd: self._take_torque, cp.ArmCmd: self._take_arm,
                                    cp.EStop: self._take_estop,
                                    cp.ControllerStatus: self._take_controller_status,
                                    cp.StepDone: self._take_step_done})
        self._dispatch = dispatcher.route
        # per id: the stream's accepting decoder and the handler (Receiver.routes): an
        # accepted frame skips the receiver's look-up and the type dispatch
        self._routes = self.rx.routes(dispatcher.handler_for)

    # -- state for reports and tests ------------------------------------------------------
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
        return np.array([d.applied() for d in self.drives])

    # -- inputs ---------------------------------------------------------------------------
    def handle(self, msg: can.Message, now: float) -> None:
        """Take one frame from the bus at ``now`` [s]."""
        route = self._routes.get(msg.arbitration_id)
        if route is not None:
            value = route[0](msg)
            if value is not None:
                take = route[1]
                if take is not None:
                    take(value, now)
                return
        try:
            value = self._decode(msg)
        except cp.FrameRejected as exc:
            if exc.reason.integrity:
                self.rejected += 1
                log.debug("emulator rejected %s", exc)
            return
        self._dispatch(value, now)

    def _take_torque(self, value: cp.TorqueCmd, now: float) -> None:
        drive = self._drive_of.get(value.node)
        if drive is not None and not (self.faults.events and self.faults.silent(now)):
            drive.command(value.torque_nm if value.mode == _TORQUE else 0.0, now)
            self.commands += 1

    def _take_arm(self, value: cp.ArmCmd, now: float) -> None:
        if value.node in self.nodes and not self.faults.silent(now):
            drive = self.drives[self.nodes.index(value.node)]
            if value.command == cp.ArmCommand.ARM:
                drive.arm(now)
                self._maybe_release(now)
            elif value.command == cp.ArmCommand.DISARM:
                drive.disarm()
            elif value.command == cp.ArmCommand.CLEAR_FAULT and drive.state == "fault":
                drive.disarm()
            elif value.command == cp.ArmCommand.RELEASE_ESTOP:
                drive.release()

    def _take_estop(self, value: cp.EStop, now: float) -> None:
        for drive in self.drives:
            drive.estop()

    def _take_controller_status(self, value: cp.ControllerStatus, now: float) -> None:
        self.controller_state = value.state
        self.controller_fault = value.fault_reason

    def _take_step_done(self, value: cp.StepDone, now: float) -> None:
        self.step_done = value.step_index

    def _maybe_release(self, now: float) -> None:
        if self.t_release is None and all(d.state == "closed_loop" for d in self.drives):
            self.t_release = now
            log.info("robot released at t=%.4f s", now)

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
        """Integrate to ``now`` [s]; return the sensor/status frames due by then, in order."""
        out: list[can.Message] = []
        imu_period, enc_period = self.imu_period, self.enc_period
        status_period = self.motors_cfg.status_period_s
        localizer = self.localizer
        inf = math.inf
        while True:
            t_imu = self._n_imu * imu_period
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
            if t_next > now + _EPS:
                break
            self._integrate(t_next)
            if t_imu <= t_next + _EPS:
                self._n_imu += 1
                self._imu_frames(t_next, out)
            if t_enc <= t_next + _EPS:
                self._n_enc += 1
                self._encoder_frames(t_next, out)
            if t_st <= t_next + _EPS:
                self._n_status += 1
                self._status_frames(t_next, out)
            if t_loc <= t_next + _EPS:
                self._fix_frames(t_next, out)
        t = self.t
        if t < now - _EPS:
            self._integrate(now)
        elif t < now:
            self.t = now          # what _integrate does with a span shorter than _EPS
        faults = self.faults
        if faults.events:
            out.extend(faults.due(now))
        return out

    def _integrate(self, t_end: float) -> None:
        if self._held:
            self._integrate_held(t_end)
            return
        drives = self.drives
        h = self.h
        tau = self._tau
        t = self.t
        t_stop = t_end - _EPS
        if t >= t_stop:
            self.t = max(t, t_end)
            return
        if self._fine_steps(t, t_end):
            return
        # bound once per call (frames are handled between calls, never inside the loop)
        indexed = tuple(enumerate(drives))
        t_release = self.t_release
        advance = self.plant.advance if t_release is not None else None
        floor = math.floor
        while t < t_stop:
            # fine steps on the grid k h, so the plant sees the same steps as the offline sim
            k = floor(t / h + _EPS) + 1
            t_grid = k * h
            t_lim = t_grid if t_grid < t_end else t_end
            # a watchdog deadline splits the step, so the torque stops exactly on time
            t1 = t_lim
            for d in drives:
                deadline = d.watchdog_deadline
                if deadline < t1:
                    t1 = deadline
            if t1 <= t:
                t1 = t_lim
            dt = t1 - t
            for j, drive in indexed:
                tau[j] = drive.step(t1, dt)
            if advance is not None:
                advance(t1 - t_release, tau, dt=dt)
            t = t1
        self.t = max(t, t_end)

    def _fine_steps(self, t: float, t_end: float) -> bool:
        """The span ``[t, t_end]`` in one compiled call when nothing but the drives' lag
        acts inside it (no watchdog deadline, no delayed command, drives whose model the
        kernel has, a rolling plant); False (nothing done) otherwise, for the general
        loop."""
        if not self._fine_rows(t, t_end):
            return False
        plant = self.plant
        t_release = self.t_release
        released = t_release is not None
        plant_t, t = fine_steps(plant.y, t, t_end, released, t_release if released else 0.0,
                                plant.t, self._fs_drv, self._fs_par, self._tau, plant.pv,
                                plant.ext, plant.dist)
        if released:
            plant.t = plant_t
        self._fine_done()
        self.t = max(t, t_end)
        return True

    def _fine_rows(self, t: float, t_end: float) -> bool:
        """Fill the kernel's drive rows for ``[t, t_end]`` from the native drives; False
        when the span needs the general loop."""
        drives = self.drives
        if self._fs_drives is not drives:
            # decided once per drive list (a subclass may set its own after __init__)
            cfg = self.motors_cfg
            self._fs_native = not self.plant.slips and all(
                type(d) is MotorDrive and d.cfg is cfg for d in drives)
            self._fs_drives = drives
        if not self._fs_native:
            return False
        cfg = self.motors_cfg
        for d in drives:
            if d.state == "closed_loop":
                # MotorDrive.step's watchdog test, false for every step of the span
                if not t_end < d._last_cmd + cfg.watchdog_s - 1e-12:
                    return False
                # the first command not yet due must stay so for the whole span
                for effective, _ in d._queue:
                    if effective > t:
                        if not effective > t_end + 1e-12:
                            return False
                        break
        torque, target, armed = self._fs_rows[:3]
        for j, d in enumerate(drives):
            if d.state != "closed_loop":
                armed[j] = 0.0
                continue
            # commands already due are taken by the first fine step, as MotorDrive.step does
            queue = d._queue
            while queue and queue[0][0] <= t:
                d._target = queue.popleft()[1]
            # element by element: a tuple into a column goes through an array conversion
            torque[j] = d.torque
            target[j] = d._target
            armed[j] = 1.0
        return True

    def _fine_done(self) -> None:
        """The drives' torques reached by the kernel, back into the drive models."""
        reached = self._fs_drv[0].tolist()
        for j, d in enumerate(self.drives):
            if d.state == "closed_loop":
                d.torque = reached[j]

    def _integrate_held(self, t_end: float) -> None:
        # drives without lag or delay hold their torque between commands and watchdog
        # deadlines: one RK4 call per span, on the same h-grid as the general path
        while self.t < t_end - _EPS:
            t1 = min(t_end, *(d.watchdog_deadline for d in self.drives))
            if t1 <= self.t:
                t1 = t_end
            for j, drive in enumerate(self.drives):
                self._tau[j] = drive.step(self.t, 0.0)
            if self.t_release is not None:
                self.plant.advance(t1 - self.t_release, self._tau, dt=self.h)
            self.t = t1
            for drive in self.drives:
                drive.step(t1, 0.0)
        self.t = max(self.t, t_end)

    def _emit(self, out: list[can.Message], stream: str, msg: can.Message, t: float) -> None:
        # every outgoing frame passes the fault injector, which may drop or delay it
        sent = self.faults.process(stream, msg, t)
        if sent is not None:
            out.append(sent)

    def _imu_frames(self, t: float, out: list[can.Message]) -> None:
        plant = self.plant
        if plant.slips:
            self._imu_frames_slipping(t, out)
            return
        imu = self.imu
        reading = self._imu_reading
        noise = imu.noise
        # plant acceleration, sensor model and the frames' clip in one compiled call
        saturated = imu_values(plant.y, plant.t, self._tau, plant.pv, plant.ext, plant.dist,
                               self.t_release is not None, imu._geom, imu._par,
                               imu._z.take() if noise else imu._no_draws, noise, imu._has_mag,
                               imu._bias, _LIMITS, reading)
        self._imu_out(t, out, reading.tolist(), 1 if saturated else 0)

    def _imu_frames_slipping(self, t: float, out: list[can.Message]) -> None:
        y = self.plant.y
        alpha = self.plant.accel(self._tau)[0:3] if self.t_release is not None else self._zero3
        # a slipping shell's centre does not accelerate as alpha x r (hil_bench.plant.slip)
        ca = self.plant.centre_accel(self._tau) if self.t_release is not None else None
        reading = self._imu_reading
        saturated = self.imu.measure_into(y[2:6], y[6:9], alpha, reading, ca)
        # clipped to the frames' ranges; saturation is flagged in the status bits
        r = reading.tolist()
        g, a = _LIMITS[0], _LIMITS[1]
        r[0:6] = [_clip(r[0], g), _clip(r[1], g), _clip(r[2], g),
                  _clip(r[3], a), _clip(r[4], a), _clip(r[5], a)]
        self._imu_out(t, out, r, 1 if saturated else 0)

    def _imu_out(self, t: float, out: list[can.Message], r: list[float], status: int) -> None:
        # r: gyro and accel already clipped to the frames' ranges, mag
        tx = self.tx
        gyro = tx.imu_gyro(r[0], r[1], r[2], status, t)
        accel = tx.imu_accel(r[3], r[4], r[5], status, t)
        mag = (tx.imu_mag(r[6], r[7], r[8], timestamp=t)
               if self.has_mag and (self._n_imu - 1) % 10 == 0 else None)
        if self.faults.events:
            emit = self._emit
            emit(out, "imu", gyro, t)
            emit(out, "imu", accel, t)
            if mag is not None:
                emit(out, "imu", mag, t)
        else:
            out.append(gyro)
            out.append(accel)
            if mag is not None:
                out.append(mag)

    def _encoder_frames(self, t: float, out: list[can.Message]) -> None:
        enc = self.enc
        noisy, lsb, rate_std, rate_range = self._enc_args
        values = self._enc_values
        encoder_values(self.plant.y, enc._z.take() if noisy else enc._no_draws, noisy,
                       lsb, rate_std, rate_range, _LIMITS, values)
        a0, a1, r0, r1 = values.tolist()
        encoder = self.tx.encoder
        n0, n1 = self.nodes
        m0 = encoder(n0, a0, r0, t)
        m1 = encoder(n1, a1, r1, t)
        if self.faults.events:
            self._emit(out, "encoder", m0, t)
            self._emit(out, "encoder", m1, t)
        else:
            out.append(m0)
            out.append(m1)

    def _fix_frames(self, t: float, out: list[can.Message]) -> None:
        for fix in self.localizer.step(t, self.plant.y[0:2]):
            if fix.age > 0.254 + _EPS:    # the frame's Age tops out at 254 ms: not sent
                continue
            try:
                msg = self.tx.position_fix(fix.x, fix.y, fix.std, fix.age, timestamp=t)
            except cp.EncodeError:        # outside the frame's +-16.383 m
                continue
            self.fixes_sent += 1
            self.fix_log.append((fix.t_capture, t, fix.error, fix.outlier))
            self._emit(out, "localizer", msg, t)

    def _status_frames(self, t: float, out: list[can.Message]) -> None:
        for node, drive in zip(self.nodes, self.drives, strict=True):
            torque = _clip(drive.applied(), 30.0)
            current = _clip(torque / _TORQUE_CONSTANT, 40.0)
            msg = self.tx.motor_status(node, MOTOR_STATE[drive.state], MOTOR_FAULT[drive.fault],
                                       torque, current, _BUS_VOLTAGE, timestamp=t)
            self._emit(out, "motor_status", msg, t)
