"""Frames into the controller: the routed receive, the per-type handlers and the samples
they buffer for the next period.

:class:`FrameIntake` runs for each received frame (:attr:`FrameIntake.handle`, a
:class:`can_protocol.Router`): a frame of the drive family's own framing goes to the
family; the E2E receiver validates the others (integrity rejections feed the fault
monitor), then one handler per frame type puts its values into preallocated buffers and
marks the stream fresh in the supervisor's table. The next tick hands the buffered
samples to the estimator (:meth:`FrameIntake.feed`). The operator's commands (ArmCmd,
EStop) are handed on to the core at once; the Setpoint and TargetPoint frames to the
handlers given for them (the status/setpoint reporter's).
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping
from typing import Any

import can
import numpy as np

import can_protocol as cp
from can_protocol.codecs import CODECS
from firmware_py.config.drives import DrivesConfig
from firmware_py.drives import family_class
from firmware_py.estimation.estimator import ShellEstimator
from firmware_py.runtime.auth import auth_receive_ids
from firmware_py.runtime.fixes import take_fixes
from firmware_py.runtime.supervisor import Supervisor

__all__ = ["STREAMS", "STREAM_FUNCTION", "FrameIntake", "receive_filters"]

# the core's logger: the controller's records under one name, whichever part writes them
log = logging.getLogger("firmware_py.runtime.core")

# the stateless Step decoder (step_of), without the public wrapper's extra call
_decode_step = CODECS[cp.Function.STEP].decode

#: Sensor streams that must all be fresh to arm and to keep running.
STREAMS: tuple[str, ...] = ("imu_gyro", "imu_accel", "encoder_0", "encoder_1")
#: The function code of each stream (the status frame's fault detail of a stale stream).
STREAM_FUNCTION = {"imu_gyro": cp.Function.IMU_GYRO, "imu_accel": cp.Function.IMU_ACCEL,
                   "encoder_0": cp.Function.ENCODER, "encoder_1": cp.Function.ENCODER}


def receive_filters(bus: cp.BusConfig, drives: DrivesConfig | None = None,
                    auth: bool = False) -> list[dict[str, int]]:
    """python-can ``can_filters`` for exactly the frames the controller consumes (installed
    in the kernel on socketcan); the drives' frames are those of ``drives``' family;
    ``auth``: with the frames authentication needs (:func:`auth_receive_ids`)."""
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
    if auth:
        ids += auth_receive_ids(bus)
    if family.raw_extended:      # the family's 29-bit ids
        return [{"can_id": i, "can_mask": 0x7FF, "extended": False} for i in sorted(set(ids))] \
            + [{"can_id": i, "can_mask": 0x1FFFFFFF, "extended": True}
               for i in sorted(set(drive_ids))]
    ids += drive_ids
    return [{"can_id": i, "can_mask": 0x7FF, "extended": False} for i in sorted(set(ids))]


class FrameIntake:
    """The controller's receiving side and the samples of the current period.

    Parameters
    ----------
    bus : the bus's node numbers.
    rx : the controller's E2E receiver.
    sup : the supervisor: its freshness table (``last_seen``), ``rejected``, ``state``.
    fault : ``fault(reason, detail)``, a fault found in a frame.
    command : ``command(arm_command, now)``, an operator's ArmCmd addressed to us.
    estop : ``estop(now)``, an E-stop from another node.
    handlers : further handlers by frame type (the live setpoints').

    :meth:`connect` routes to the drive family as well (its contract handlers, raw ids
    and frames): the family is built after the intake, since it binds
    :meth:`joint_sample` when it is made. Then :attr:`handle` and :attr:`handle_all` take
    frames (the router's bound methods);
    :meth:`feed` hands the period's samples to the estimator; :attr:`pending_step` is the
    period's lock-step frame; :meth:`joint_sample` is the drive family's way in.
    """

    def __init__(self, bus: cp.BusConfig, rx: cp.Receiver, sup: Supervisor,
                 fault: Callable[[str, int], None],
                 command: Callable[[cp.ArmCommand, float], None],
                 estop: Callable[[float], None],
                 handlers: Mapping[type, Callable[[Any, float], None]] | None = None) -> None:
        self._bus = bus
        self._sup = sup
        self._fault = fault
        self._command = command
        self._estop = estop
        self._step_id = cp.frame_id(bus, cp.Function.STEP, bus.bench)
        self._bench = bus.bench
        # the latest IMU sample (None until one arrived) and its preallocated buffers
        self.gyro: np.ndarray | None = None
        self.accel: np.ndarray | None = None
        self._gyro_buf = np.zeros(3)
        self._accel_buf = np.zeros(3)
        self._last_seen = sup.last_seen
        self._encoder_streams = tuple(f"encoder_{j}" for j in range(len(bus.motors)))
        # the joint samples (model coordinates) and the new-sample flags, cleared by feed
        self.q = np.zeros(2)
        self.dq = np.zeros(2)
        self._imu_new = False
        self._enc_new = False
        #: the function code of the last integrity rejection (a fault's detail)
        self.last_rejected_function = 0
        #: (step index, virtual time [s]) of the lock-step frame taken since the last
        #: tick, or None; the tick that answers it sets it back to None
        self.pending_step: tuple[int, float] | None = None
        #: authenticated bus: a step is taken only as the next of the sequence (a
        #: replayed step frame is refused by its index alone)
        self.strict_steps = False
        self._next_step: int | None = None
        # position fixes since the last feed: (x, y, std, capture time on the core's clock)
        self._fixes: list[tuple[float, float, float, float]] = []
        table = {cp.ImuGyro: self._take_gyro, cp.ImuAccel: self._take_accel,
                 cp.Step: self._take_step, cp.ArmCmd: self._take_arm,
                 cp.EStop: self._take_estop, cp.PositionFix: self._take_fix}
        table.update(handlers or {})
        self._rx = rx
        self._table = table

    def connect(self, drives: Any, gate: Any = None) -> None:
        """Route to the drive family too: its contract handlers (the contract's motor
        frames are consumed only by a family that speaks them) and its own ids first.
        ``gate``: the secure node of an authenticated bus, its admission in the routes."""
        table = dict(self._table)
        table.update(drives.contract_handlers())
        #: the routed receive (can_protocol.routing)
        self.router = cp.Router(self._rx, table, self._rejected, raw_ids=drives.raw_ids,
                                raw_extended=drives.raw_extended, raw=drives.handle_raw,
                                gate=gate)
        self.handle = self.router.handle
        self.handle_all = self.router.handle_all

    # -- the lock-step frame ------------------------------------------------------------
    @property
    def step_frame_id(self) -> int:
        """Identifier of the bench's lock-step frame (the only id :meth:`step_of` accepts)."""
        return self._step_id

    def step_of(self, msg: can.Message, payload: bytes | bytearray | None = None
                ) -> tuple[int, float] | None:
        """(step index, virtual time [s]) if ``msg`` is a valid lock-step frame, else None.

        Stateless (no counter check): the shell uses it to learn a step's time before
        handing the step's frames to :attr:`handle`. ``payload``: the contract's payload
        when it is not the frame's whole data (a secured CAN FD frame's leading bytes).
        """
        if msg.arbitration_id != self._step_id or msg.is_extended_id:
            return None
        try:
            step = _decode_step(self._bench, msg.data if payload is None else payload)
        except cp.FrameRejected:
            return None
        return step.step_index, step.virtual_time_us * 1e-6

    # -- once per period ----------------------------------------------------------------
    def feed(self, est: Any, dt: float, now: float) -> None:
        """Predict ``est`` over ``dt`` [s] and hand it the samples since the last feed."""
        imu = self._imu_new and self.gyro is not None and self.accel is not None
        if imu and type(est) is ShellEstimator:
            est.predict_update_imu(dt, self.gyro, self.accel, now)   # one kernel call
        else:
            est.predict(dt)
            if imu:
                est.update_imu(self.gyro, self.accel, now)
        if self._enc_new:
            est.update_encoders(self.q, self.dq, now)
        if self._fixes:
            take_fixes(est, self._fixes, now)
        self._imu_new = False
        self._enc_new = False

    def joint_sample(self, j: int, q: float, dq: float, now: float) -> None:
        """Joint ``j``'s angle [rad] and rate [rad/s] in the model's coordinates (from a
        drive family's own frames)."""
        self.q[j] = q
        self.dq[j] = dq
        self._enc_new = True
        self._last_seen[self._encoder_streams[j]] = now

    # -- the router's rejections and the per-type handlers ------------------------------
    def _rejected(self, exc: cp.FrameRejected, now: float) -> None:
        self.last_rejected_function = int(exc.function) if exc.function is not None else 0
        self._sup.rejected(exc.reason.value, now)
        log.debug("rejected %s", exc)

    # sensor values go into preallocated buffers (the estimator copies what it keeps),
    # freshness straight into the supervisor's table
    def _take_gyro(self, value: cp.ImuGyro, now: float) -> None:
        g = self._gyro_buf
        g[0] = value.wx
        g[1] = value.wy
        g[2] = value.wz
        self.gyro = g
        self._imu_new = True
        self._last_seen["imu_gyro"] = now

    def _take_accel(self, value: cp.ImuAccel, now: float) -> None:
        a = self._accel_buf
        a[0] = value.ax
        a[1] = value.ay
        a[2] = value.az
        self.accel = a
        self._last_seen["imu_accel"] = now

    def _take_fix(self, value: cp.PositionFix, now: float) -> None:
        if value.node == self._bus.localizer:
            self._fixes.append((value.x_m, value.y_m, cp.fix_std_m(value.quality),
                                now - value.age_s))

    def _take_step(self, value: cp.Step, now: float) -> None:
        if value.node != self._bench:
            return
        if self.strict_steps:
            index = value.step_index
            if self._next_step is not None and index != self._next_step:
                self._sup.rejected("auth_step_sequence", now)
                log.warning("step %d refused: step %d expected", index, self._next_step)
                return
            self._next_step = (index + 1) & 0xFFFF
        self.pending_step = (value.step_index, value.virtual_time_us * 1e-6)

    def _take_arm(self, value: cp.ArmCmd, now: float) -> None:
        if value.node == self._bus.controller:
            self._command(value.command, now)

    def _take_estop(self, value: cp.EStop, now: float) -> None:
        if value.node != self._bus.controller:
            self._estop(now)
