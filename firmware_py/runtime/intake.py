"""Frames into :class:`~firmware_py.runtime.core.ControllerCore`: validation, the per-type
handlers and the operator's commands.

:class:`FrameIntake` is the part of the core that :meth:`~FrameIntake.handle` runs for
each received frame: the E2E receiver validates it (integrity rejections feed the fault
monitor), then one handler per frame type puts its values into preallocated buffers,
which the next tick reads, and marks the stream fresh in the supervisor's table. Arm,
disarm, clear and release act on the state machine at once and queue the matching
commands to the drives for the next tick's frames.

It is a base class of the core, not an object of its own, so that a frame costs one
method call and the tick reads the buffers as the core's own attributes (the hot path
has no extra indirection).
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable
from typing import Any

import can
import numpy as np

import can_protocol as cp
from can_protocol.codecs import CODECS
from firmware_py.config.drives import DrivesConfig
from firmware_py.drives import family_class
from firmware_py.runtime.supervisor import Supervisor

__all__ = ["STREAMS", "STREAM_FUNCTION", "FrameIntake", "receive_filters"]

# the core's logger: a rejected frame is logged under the name it always had
log = logging.getLogger("firmware_py.runtime.core")

# the stateless Step decoder (step_of), without the public wrapper's extra call
_decode_step = CODECS[cp.Function.STEP].decode

#: Sensor streams that must all be fresh to arm and to keep running.
STREAMS: tuple[str, ...] = ("imu_gyro", "imu_accel", "encoder_0", "encoder_1")
#: The function code of each stream (the status frame's fault detail of a stale stream).
STREAM_FUNCTION = {"imu_gyro": cp.Function.IMU_GYRO, "imu_accel": cp.Function.IMU_ACCEL,
                   "encoder_0": cp.Function.ENCODER, "encoder_1": cp.Function.ENCODER}


def receive_filters(bus: cp.BusConfig, drives: DrivesConfig | None = None
                    ) -> list[dict[str, int]]:
    """python-can ``can_filters`` for exactly the frames the controller consumes (installed
    in the kernel on socketcan); the drives' frames are those of ``drives``' family."""
    F = cp.Function
    wanted = [(F.IMU_GYRO, bus.imu), (F.IMU_ACCEL, bus.imu), (F.IMU_MAG, bus.imu),
              (F.STEP, bus.bench), (F.ARM_CMD, bus.controller), (F.SETPOINT, bus.controller),
              (F.TARGET_POINT, bus.controller)]
    ids = [cp.frame_id(bus, f, n) for f, n in wanted]
    drives = drives or DrivesConfig()
    family = family_class(drives.kind)
    drive_ids = family.receive_ids(drives, bus)
    ids.append(cp.frame_id(bus, F.ESTOP, bus.bench))
    ids.append(cp.frame_id(bus, F.POSITION_FIX, bus.localizer))
    if family.raw_extended:      # the family's 29-bit ids
        return [{"can_id": i, "can_mask": 0x7FF, "extended": False} for i in sorted(set(ids))] \
            + [{"can_id": i, "can_mask": 0x1FFFFFFF, "extended": True}
               for i in sorted(set(drive_ids))]
    ids += drive_ids
    return [{"can_id": i, "can_mask": 0x7FF, "extended": False} for i in sorted(set(ids))]


class FrameIntake:
    """The receiving half of the controller core (a base class of ``ControllerCore``).

    Uses the core's ``bus``, ``motors``, ``rx``, ``tx``, ``sup`` and ``_fault``; owns the
    state set up by :meth:`_init_intake`.
    """

    # set by ControllerCore.__init__ before _init_intake
    bus: cp.BusConfig
    motors: tuple[int, ...]
    rx: cp.Receiver
    tx: cp.Sender
    sup: Supervisor
    drives: Any
    _fault: Callable[..., None]

    def _init_intake(self) -> None:
        self._step_id = cp.frame_id(self.bus, cp.Function.STEP, self.bus.bench)
        self._bench = self.bus.bench
        # the latest IMU sample (None until one arrived) and its preallocated buffers
        self._gyro: np.ndarray | None = None
        self._accel: np.ndarray | None = None
        self._gyro_buf = np.zeros(3)
        self._accel_buf = np.zeros(3)
        self._last_seen = self.sup.last_seen
        self._encoder_streams = tuple(f"encoder_{j}" for j in range(len(self.motors)))
        handlers = {cp.ImuGyro: self._take_gyro, cp.ImuAccel: self._take_accel,
                    cp.Step: self._take_step,
                    cp.ArmCmd: self._take_arm, cp.EStop: self._take_estop,
                    cp.Setpoint: self._take_setpoint, cp.PositionFix: self._take_fix,
                    cp.TargetPoint: self._take_target}
        # the contract's motor frames are consumed only by a family that speaks them
        drives = self.drives
        handlers.update(drives.contract_handlers())
        dispatcher = cp.Dispatcher(handlers)
        self._dispatch = dispatcher.route
        self._decode = self.rx.decode
        # per id of the contract: its stream's accepting decoder and the handler of its
        # frame type (None: decoded, counted, dropped). A frame it accepts skips the
        # receiver's look-up and the type dispatch; any other takes the full path
        self._routes = self.rx.routes(dispatcher.handler_for)
        # ids of the family's own framing, handed to it before the contract's receiver
        self._drive_ids = drives.raw_ids
        self._drive_ext = drives.raw_extended
        # new-sample flags, cleared by the tick that hands the samples to the estimator
        self._imu_new = False
        self._q = np.zeros(2)
        self._dq = np.zeros(2)
        self._enc_new = False
        self._last_rejected_function = 0
        self._pending_step: tuple[int, float] | None = None
        # position fixes since the last tick: (x, y, std, capture time on the core's clock)
        self._fixes: list[tuple[float, float, float, float]] = []
        # commands to the drives queued between ticks; the next tick sends them first
        self._events: list[can.Message] = []

    @property
    def step_frame_id(self) -> int:
        """Identifier of the bench's lock-step frame (the only id :meth:`step_of` accepts)."""
        return self._step_id

    def step_of(self, msg: can.Message) -> tuple[int, float] | None:
        """(step index, virtual time [s]) if ``msg`` is a valid lock-step frame, else None.

        Stateless (no counter check): the shell uses it to learn a step's time before
        handing the step's frames to :meth:`handle`.
        """
        if msg.arbitration_id != self._step_id or msg.is_extended_id:
            return None
        try:
            step = _decode_step(self._bench, msg.data)
        except cp.FrameRejected:
            return None
        return step.step_index, step.virtual_time_us * 1e-6

    def handle(self, msg: can.Message, now: float) -> None:
        """Validate and take one received frame (``now`` = receive time [s])."""
        self.handle_all((msg,), now)

    def handle_all(self, msgs: Iterable[can.Message], now: float) -> None:
        """:meth:`handle` each of ``msgs`` in order, all at ``now`` (a lock-step period's
        frames), the tables looked up once for them. A frame of the drive family's own
        framing goes to the family; a frame its stream's decoder accepts
        (``Receiver.routes``) to its handler; any other through the receiver's general
        path, which finds and counts the rejection."""
        drive_ids, drive_ext = self._drive_ids, self._drive_ext
        get, slow = self._routes.get, self._handle_checked
        for msg in msgs:
            fid = msg.arbitration_id
            if fid in drive_ids and msg.is_extended_id == drive_ext:
                self.drives.handle_raw(msg, now)
                continue
            route = get(fid)
            if route is not None:
                value = route[0](msg)
                if value is not None:
                    take = route[1]
                    if take is not None:
                        take(value, now)
                    continue
            slow(msg, now)

    def _handle_checked(self, msg: can.Message, now: float) -> None:
        # the receiver's full path: the value, or the rejection found and counted
        try:
            value = self._decode(msg)
        except cp.FrameRejected as exc:
            if exc.reason.integrity:
                self._last_rejected_function = int(exc.function) if exc.function is not None else 0
                self.sup.rejected(exc.reason.value, now)
                log.debug("rejected %s", exc)
            return
        self._dispatch(value, now)

    # the per-type handlers of :meth:`handle`; sensor values go into preallocated buffers
    # (the estimator copies what it keeps), freshness straight into the supervisor's table
    def _take_gyro(self, value: cp.ImuGyro, now: float) -> None:
        g = self._gyro_buf
        g[0] = value.wx
        g[1] = value.wy
        g[2] = value.wz
        self._gyro = g
        self._imu_new = True
        self._last_seen["imu_gyro"] = now

    def _take_accel(self, value: cp.ImuAccel, now: float) -> None:
        a = self._accel_buf
        a[0] = value.ax
        a[1] = value.ay
        a[2] = value.az
        self._accel = a
        self._last_seen["imu_accel"] = now

    def _take_fix(self, value: cp.PositionFix, now: float) -> None:
        if value.node == self.bus.localizer:
            self._fixes.append((value.x_m, value.y_m, cp.fix_std_m(value.quality),
                                now - value.age_s))

    def _take_step(self, value: cp.Step, now: float) -> None:
        if value.node == self.bus.bench:
            self._pending_step = (value.step_index, value.virtual_time_us * 1e-6)

    def _take_setpoint(self, value: cp.Setpoint, now: float) -> None:
        # velocity setpoints drive a [reference] kind = "setpoint" law while running only
        # (the law's clock starts at the release); other modes are reserved
        gen = getattr(self.law, "setpoints", None)
        if (gen is not None and value.node == self.bus.controller and value.mode == 0
                and self.sup.state == "running"):
            gen.command(now - self._t_run0, value.vx, value.vy)

    def _take_target(self, value: cp.TargetPoint, now: float) -> None:
        # a target point for the same law, while running only (a destination: no timeout)
        gen = getattr(self.law, "setpoints", None)
        if gen is not None and value.node == self.bus.controller and self.sup.state == "running":
            gen.target(now - self._t_run0, value.x_m, value.y_m, value.speed)

    def _take_arm(self, value: cp.ArmCmd, now: float) -> None:
        if value.node == self.bus.controller:
            self._command(value.command, now)

    def _take_estop(self, value: cp.EStop, now: float) -> None:
        if value.node != self.bus.controller:
            self.sup.estop()
            self._events.extend(self.drives.estop_frames(now))

    def _command(self, command: cp.ArmCommand, now: float) -> None:
        if command == cp.ArmCommand.ARM:
            latched = getattr(self.estimator, "fault_reason", None)
            if latched and self.sup.state != "estop":
                # arming would fault on the first running tick: say so now instead
                log.warning("arm refused: estimator fault %s latched (restart the "
                            "controller to re-initialise the estimator)", latched)
            elif self.drives.may_arm(now) and self.sup.arm(now):
                self._to_motors(cp.ArmCommand.ARM, now)
        elif command == cp.ArmCommand.DISARM:
            self.sup.disarm()
            self._to_motors(cp.ArmCommand.DISARM, now)
        elif command == cp.ArmCommand.CLEAR_FAULT:
            if self.sup.state == "fault":
                self.sup.disarm()
        elif command == cp.ArmCommand.RELEASE_ESTOP:
            self.sup.release()
            self._to_motors(cp.ArmCommand.RELEASE_ESTOP, now)

    def _to_motors(self, command: cp.ArmCommand, now: float) -> None:
        self._events.extend(self.drives.command(command, now))

    # the drive family's calls back into the core (firmware_py.drives.base.DriveHost)
    def joint_sample(self, j: int, q: float, dq: float, now: float) -> None:
        """Joint ``j``'s angle [rad] and rate [rad/s] in the model's coordinates."""
        self._q[j] = q
        self._dq[j] = dq
        self._enc_new = True
        self._last_seen[self._encoder_streams[j]] = now

    def drive_fault(self, reason: str, node: int) -> None:
        """A fault named by the drive family (zero torque from the next tick)."""
        self._fault(reason, detail=node)

    def stream_fresh(self, stream: str, now: float) -> None:
        """One of the drive family's own supervisor streams, fresh at ``now`` [s]."""
        self._last_seen[stream] = now

    def contract_sender(self) -> cp.Sender:
        """The core's sender of the sphere contract."""
        return self.tx
