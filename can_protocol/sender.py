"""Send path: build ``can.Message`` frames with the sender's alive counters and CRC.

One :class:`Sender` per side (controller, bench/emulator): it keeps one alive counter
per (function, node) stream, starting at 0, advanced only when a frame was built.
Deterministic: the same calls give bit-identical frames.

>>> cfg = BusConfig()
>>> tx = Sender(cfg, own_node=cfg.controller)
>>> msg = tx.torque_cmd(cfg.motors[1], -0.75)
>>> hex(msg.arbitration_id), msg.dlc
('0x43', 4)
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import can

from can_protocol.codecs import CODECS
from can_protocol.enums import (
    ArmCommand,
    ControllerState,
    FaultReason,
    MotorFault,
    MotorState,
    StepStatus,
    TorqueMode,
)
from can_protocol.errors import EncodeError
from can_protocol.frames import FRAME_TYPES, Frame, fix_quality
from can_protocol.ids import BusConfig, Function, id_table

__all__ = ["Sender"]

_FUNCTION_OF = {cls: f for f, cls in FRAME_TYPES.items()}
# The functions as module constants: in Python 3.11 each ``Function.X`` is a descriptor
# call (about ten dict look-ups), and every frame built names one.
_ESTOP, _TORQUE_CMD, _ARM_CMD, _ENCODER = (Function.ESTOP, Function.TORQUE_CMD,
                                           Function.ARM_CMD, Function.ENCODER)
_IMU_GYRO, _IMU_ACCEL, _IMU_MAG = Function.IMU_GYRO, Function.IMU_ACCEL, Function.IMU_MAG
_STEP, _STEP_DONE, _MOTOR_STATUS = Function.STEP, Function.STEP_DONE, Function.MOTOR_STATUS
_CONTROLLER_STATUS, _CONTROLLER_TIMING = Function.CONTROLLER_STATUS, Function.CONTROLLER_TIMING
#: ControllerTiming's saturation per field (ComputeP50, ComputeP99, ComputeMax, JitterMax)
_TIMING_MAX = (1023, 8191, 8191, 65535)
# the generated message builders of the frames sent every period (codegen._message_source)
_MAKE_TORQUE, _MAKE_ENCODER = CODECS[_TORQUE_CMD].message, CODECS[_ENCODER].message
_MAKE_GYRO, _MAKE_ACCEL = CODECS[_IMU_GYRO].message, CODECS[_IMU_ACCEL].message
_MAKE_STEP, _MAKE_STEP_DONE = CODECS[_STEP].message, CODECS[_STEP_DONE].message
_MAKE_MOTOR_STATUS = CODECS[_MOTOR_STATUS].message
_MAKE_CONTROLLER_STATUS = CODECS[_CONTROLLER_STATUS].message


class Sender:
    """Frame builder of one node.

    Parameters
    ----------
    config : node ids and identifier layout.
    own_node : this side's node id (the node of its E-stop, Step, StepDone and
        controller status frames).
    """

    def __init__(self, config: BusConfig, own_node: int) -> None:
        self.config = config
        self.own_node = own_node
        self._ids = {(f, n): fid for f, n, fid in id_table(config)}
        # every stream's next alive counter, from 0
        self._counters: dict[int, int] = dict.fromkeys(self._ids.values(), 0)
        self._fd = config.fd
        self._make = {f: c.message for f, c in CODECS.items()}
        # per function: node -> identifier (the hot builders look the node up directly)
        self._fids: dict[Function, dict[int, int]] = {f: {} for f in CODECS}
        for (f, n), fid in self._ids.items():
            self._fids[f][n] = fid
        self._torque_ids, self._encoder_ids = self._fids[_TORQUE_CMD], self._fids[_ENCODER]
        self._status_ids = self._fids[_MOTOR_STATUS]
        # the streams of this node and of the IMU: one identifier each (None: not in the
        # contract, the builder raises)
        self._step_fid = self._ids.get((_STEP, own_node))
        self._step_done_fid = self._ids.get((_STEP_DONE, own_node))
        self._status_fid = self._ids.get((_CONTROLLER_STATUS, own_node))
        self._gyro_fid = self._ids.get((_IMU_GYRO, config.imu))
        self._accel_fid = self._ids.get((_IMU_ACCEL, config.imu))

    def _id(self, function: Function, node: int) -> int:
        fid = self._ids.get((function, node))
        if fid is None:
            raise EncodeError(f"{function.name} for node {node} is not in the contract")
        return fid

    def next_counter(self, function: Function, node: int) -> int:
        """The alive counter the next frame of this stream will carry."""
        return self._counters[self._id(function, node)]

    def _build(self, function: Function, node: int, values: tuple, timestamp: float
               ) -> can.Message:
        fid = self._ids.get((function, node))
        if fid is None:
            fid = self._id(function, node)
        # the generated builder: checked payload of the stream's counter, the message
        return self._make[function](self._counters, fid, node, timestamp, self._fd, *values)

    def frame(self, frame: Frame, timestamp: float = 0.0) -> can.Message:
        """Any frame tuple as a message; its ``counter`` is replaced by the stream's."""
        function = _FUNCTION_OF.get(type(frame))
        if function is None:
            raise EncodeError(f"not a frame of the contract: {frame!r}")
        return self._build(function, frame[0], tuple(frame[2:]), timestamp)

    def estop(self, reason: FaultReason, timestamp: float = 0.0) -> can.Message:
        """E-stop from this node."""
        return self._build(_ESTOP, self.own_node, (reason,), timestamp)

    def torque_cmd(self, node: int, torque_nm: float, mode: TorqueMode = TorqueMode.TORQUE,
                   timestamp: float = 0.0) -> can.Message:
        """Torque set point [N m] to motor controller ``node``."""
        try:
            fid = self._torque_ids[node]
        except KeyError:
            fid = self._id(_TORQUE_CMD, node)
        return _MAKE_TORQUE(self._counters, fid, node, timestamp, self._fd, mode, torque_nm)

    def torque_cmds(self, nodes: Sequence[int], torques_nm: Iterable[float],
                    mode: TorqueMode = TorqueMode.TORQUE, timestamp: float = 0.0
                    ) -> list[can.Message]:
        """:meth:`torque_cmd` of each node with its torque [N m], in order (one call for a
        period's commands); ``nodes`` and ``torques_nm`` of the same length."""
        ids, counters, fd = self._torque_ids, self._counters, self._fd
        out = []
        for node, torque_nm in zip(nodes, torques_nm, strict=True):
            fid = ids.get(node)
            if fid is None:
                fid = self._id(_TORQUE_CMD, node)
            out.append(_MAKE_TORQUE(counters, fid, node, timestamp, fd, mode, torque_nm))
        return out

    def arm_cmd(self, node: int, command: ArmCommand, timestamp: float = 0.0) -> can.Message:
        """Arm/disarm/clear/release command to ``node``."""
        return self._build(_ARM_CMD, node, (command,), timestamp)

    def setpoint(self, node: int, vx: float, vy: float, timestamp: float = 0.0) -> can.Message:
        """Operator's velocity setpoint [m/s] to controller ``node``."""
        return self._build(Function.SETPOINT, node, (0, vx, vy), timestamp)

    def target_point(self, node: int, x_m: float, y_m: float, speed: float = 0.0,
                     timestamp: float = 0.0) -> can.Message:
        """Operator's target point [m] to controller ``node``, cruise ``speed`` [m/s]
        (0: the path's speed limit; sent in 0.05 m/s steps)."""
        return self._build(Function.TARGET_POINT, node, (speed, x_m, y_m), timestamp)

    def encoder(self, node: int, angle_rad: float, velocity_rad_s: float,
                timestamp: float = 0.0) -> can.Message:
        """Joint angle [rad] and velocity [rad/s] of motor controller ``node``."""
        try:
            fid = self._encoder_ids[node]
        except KeyError:
            fid = self._id(_ENCODER, node)
        return _MAKE_ENCODER(self._counters, fid, node, timestamp, self._fd, angle_rad,
                             velocity_rad_s)

    def imu_gyro(self, wx: float, wy: float, wz: float, status: int = 0,
                 timestamp: float = 0.0) -> can.Message:
        """Angular rate in the IMU frame [rad/s] from node ``config.imu``."""
        fid = self._gyro_fid
        if fid is None:
            fid = self._id(_IMU_GYRO, self.config.imu)
        return _MAKE_GYRO(self._counters, fid, self.config.imu, timestamp, self._fd, status,
                          wx, wy, wz)

    def imu_accel(self, ax: float, ay: float, az: float, status: int = 0,
                  timestamp: float = 0.0) -> can.Message:
        """Specific force in the IMU frame [m/s^2] from node ``config.imu``."""
        fid = self._accel_fid
        if fid is None:
            fid = self._id(_IMU_ACCEL, self.config.imu)
        return _MAKE_ACCEL(self._counters, fid, self.config.imu, timestamp, self._fd, status,
                           ax, ay, az)

    def imu_mag(self, mx: float, my: float, mz: float, status: int = 0,
                timestamp: float = 0.0) -> can.Message:
        """Magnetic flux density in the IMU frame [uT] from node ``config.imu``."""
        return self._build(_IMU_MAG, self.config.imu, (status, mx, my, mz), timestamp)

    def step(self, step_index: int, virtual_time_us: int, timestamp: float = 0.0
             ) -> can.Message:
        """Lock-step frame k (index taken modulo 65536) at virtual time [us]."""
        fid = self._step_fid
        if fid is None:
            fid = self._id(_STEP, self.own_node)
        return _MAKE_STEP(self._counters, fid, self.own_node, timestamp, self._fd,
                          step_index & 0xFFFF, virtual_time_us)

    def step_done(self, step_index: int, status: StepStatus = StepStatus.OK,
                  timestamp: float = 0.0) -> can.Message:
        """Lock-step answer for step k (index taken modulo 65536)."""
        fid = self._step_done_fid
        if fid is None:
            fid = self._id(_STEP_DONE, self.own_node)
        return _MAKE_STEP_DONE(self._counters, fid, self.own_node, timestamp, self._fd, status,
                               step_index & 0xFFFF)

    def motor_status(self, node: int, state: MotorState, fault: MotorFault, torque_nm: float,
                     current_a: float, bus_voltage_v: float, timestamp: float = 0.0
                     ) -> can.Message:
        """Motor-controller heartbeat of ``node``: torque [N m], current [A], bus [V]."""
        try:
            fid = self._status_ids[node]
        except KeyError:
            fid = self._id(_MOTOR_STATUS, node)
        return _MAKE_MOTOR_STATUS(self._counters, fid, node, timestamp, self._fd, state, fault,
                                  torque_nm, current_a, bus_voltage_v)

    def controller_status(self, state: ControllerState, fault_reason: FaultReason,
                          fault_detail: int = 0, overruns: int = 0, frames_rejected: int = 0,
                          timestamp: float = 0.0, degraded: bool = False) -> can.Message:
        """Controller heartbeat; the two counts are sent modulo 65536; ``degraded``: the
        position estimate runs without fixes."""
        fid = self._status_fid
        if fid is None:
            fid = self._id(_CONTROLLER_STATUS, self.own_node)
        return _MAKE_CONTROLLER_STATUS(self._counters, fid, self.own_node, timestamp, self._fd,
                                       state, fault_reason, fault_detail, overruns & 0xFFFF,
                                       frames_rejected & 0xFFFF, int(degraded))

    def position_fix(self, x_m: float, y_m: float, std_m: float, age_s: float,
                     heading_rad: float | None = None, timestamp: float = 0.0) -> can.Message:
        """Position fix [m] from node ``config.localizer``: the quality code is the smallest
        covering ``std_m``, the age [s] is rounded to 2 ms and saturated at 254 ms (a
        sender with older data should not send it), heading [rad] wrapped to [0, 2 pi)."""
        if not all(math.isfinite(v) for v in (x_m, y_m, std_m, age_s)) or std_m < 0.0 \
                or age_s < 0.0:
            raise EncodeError(f"position fix needs finite values, std and age >= 0, got "
                              f"{(x_m, y_m, std_m, age_s)!r}")
        age = min(round(age_s / 0.002), 127) * 0.002
        valid = heading_rad is not None and math.isfinite(heading_rad)
        heading = 0.0
        if valid:
            step = 2.0 * math.pi / 1024
            heading = (round((heading_rad % (2.0 * math.pi)) / step) % 1024) * step
        return self._build(Function.POSITION_FIX, self.config.localizer,
                           (fix_quality(std_m), x_m, y_m, age, int(valid), heading), timestamp)

    def controller_timing(self, compute_p50_us: float, compute_p99_us: float,
                          compute_max_us: float, jitter_max_us: float, timestamp: float = 0.0
                          ) -> can.Message:
        """Loop statistics [us], rounded and saturated to each field's range (0..1023 for
        the median, 0..8191 for the p99 and the maximum, 0..65535 for the jitter)."""
        raw = (compute_p50_us, compute_p99_us, compute_max_us, jitter_max_us)
        if not all(math.isfinite(v) for v in raw):
            raise EncodeError(f"loop statistics must be finite, got {raw!r}")
        values = tuple(min(max(round(v), 0), top) for v, top in zip(raw, _TIMING_MAX,
                                                                     strict=True))
        return self._build(_CONTROLLER_TIMING, self.own_node, values, timestamp)
