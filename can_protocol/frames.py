"""Decoded frame types: one ``NamedTuple`` per function, fields ``node, counter, ...``.

``FIELDS`` maps each type's value fields to the DBC signal they carry (and the enum the
raw code is returned as); the codecs are generated from the DBC in that field order.
"""

from __future__ import annotations

from typing import NamedTuple

from can_protocol.enums import (
    ArmCommand,
    ControllerState,
    FaultReason,
    MotorFault,
    MotorState,
    StepStatus,
    TorqueMode,
)
from can_protocol.ids import Function

__all__ = [
    "ArmCmd",
    "ControllerStatus",
    "ControllerTiming",
    "Setpoint",
    "TargetPoint",
    "DBC_NAMES",
    "EStop",
    "Encoder",
    "FIELDS",
    "FRAME_TYPES",
    "Frame",
    "ImuAccel",
    "ImuGyro",
    "ImuMag",
    "MotorStatus",
    "PositionFix",
    "Step",
    "StepDone",
    "TorqueCmd",
]


class EStop(NamedTuple):
    """E-stop from node ``node`` (the sender)."""

    node: int
    counter: int
    reason: FaultReason


class TorqueCmd(NamedTuple):
    """Torque set point to motor controller ``node`` [N m]."""

    node: int
    counter: int
    mode: TorqueMode
    torque_nm: float


class ArmCmd(NamedTuple):
    """Arm/disarm/clear/release command to node ``node``."""

    node: int
    counter: int
    command: ArmCommand


class Encoder(NamedTuple):
    """Joint angle q [rad] and velocity q' [rad/s] from motor controller ``node``."""

    node: int
    counter: int
    angle_rad: float
    velocity_rad_s: float


class ImuGyro(NamedTuple):
    """Shell angular rate in the IMU frame [rad/s]; status = IMU flags (0 healthy)."""

    node: int
    counter: int
    status: int
    wx: float
    wy: float
    wz: float


class ImuAccel(NamedTuple):
    """Shell specific force in the IMU frame [m/s^2], gravity included."""

    node: int
    counter: int
    status: int
    ax: float
    ay: float
    az: float


class ImuMag(NamedTuple):
    """Magnetic flux density in the IMU frame [uT]."""

    node: int
    counter: int
    status: int
    mx: float
    my: float
    mz: float


class Step(NamedTuple):
    """HIL lock-step: start step ``step_index`` (mod 65536) at virtual time [us]."""

    node: int
    counter: int
    step_index: int
    virtual_time_us: int

    @property
    def virtual_time_s(self) -> float:
        """Virtual time of the step [s]."""
        return self.virtual_time_us * 1e-6


class StepDone(NamedTuple):
    """HIL lock-step: step ``step_index`` (mod 65536) done by the controller ``node``."""

    node: int
    counter: int
    status: StepStatus
    step_index: int


class MotorStatus(NamedTuple):
    """Motor-controller heartbeat: state, fault, torque [N m], current [A], bus [V]."""

    node: int
    counter: int
    state: MotorState
    fault: MotorFault
    torque_nm: float
    current_a: float
    bus_voltage_v: float


class ControllerStatus(NamedTuple):
    """Controller heartbeat: state, fault reason/detail, overruns and rejections (mod 2^16);
    ``degraded`` 1 while the position estimate runs without fixes (``[localizer]``)."""

    node: int
    counter: int
    state: ControllerState
    fault_reason: FaultReason
    fault_detail: int
    overruns: int
    frames_rejected: int
    degraded: int = 0


class ControllerTiming(NamedTuple):
    """Controller loop statistics [us], each saturating at its field's range (sphere.dbc)."""

    node: int
    counter: int
    compute_p50_us: int
    compute_p99_us: int
    compute_max_us: int
    jitter_max_us: int


class PositionFix(NamedTuple):
    """Absolute position of the contact point from localizer ``node``, in the localizer's
    frame [m]; ``quality`` codes its standard deviation (:func:`fix_std_m`); age of the
    measurement at transmission [s] (2 ms steps); heading [rad, 0..2 pi) if
    ``heading_valid``."""

    node: int
    counter: int
    quality: int
    x_m: float
    y_m: float
    age_s: float
    heading_valid: int
    heading_rad: float


def fix_std_m(quality: int) -> float:
    """Standard deviation [m] of a PositionFix ``quality`` code: ``1 mm * 2^(code / 2)``
    (1 mm .. 181 mm in 16 steps)."""
    return 0.001 * 2.0 ** (quality / 2.0)


def fix_quality(std_m: float) -> int:
    """The smallest ``quality`` code whose standard deviation is at least ``std_m``
    (a sender never claims better than it has; 15 beyond 181 mm)."""
    for code in range(16):
        if fix_std_m(code) >= std_m * (1.0 - 1e-12):
            return code
    return 15


class Setpoint(NamedTuple):
    """Operator's velocity setpoint [m/s] in the plane to controller ``node``."""

    node: int
    counter: int
    mode: int
    vx: float
    vy: float


class TargetPoint(NamedTuple):
    """Operator's target point [m] in the plane to controller ``node``, with the cruise
    speed [m/s] to go there at (0: the path's speed limit)."""

    node: int
    counter: int
    speed: float
    x_m: float
    y_m: float


Frame = (EStop | TorqueCmd | ArmCmd | Encoder | ImuGyro | ImuAccel | ImuMag | Step | StepDone
         | MotorStatus | ControllerStatus | ControllerTiming | PositionFix | Setpoint
         | TargetPoint)

FRAME_TYPES: dict[Function, type] = {
    Function.ESTOP: EStop,
    Function.TORQUE_CMD: TorqueCmd,
    Function.ARM_CMD: ArmCmd,
    Function.ENCODER: Encoder,
    Function.IMU_GYRO: ImuGyro,
    Function.IMU_ACCEL: ImuAccel,
    Function.IMU_MAG: ImuMag,
    Function.STEP: Step,
    Function.STEP_DONE: StepDone,
    Function.MOTOR_STATUS: MotorStatus,
    Function.CONTROLLER_STATUS: ControllerStatus,
    Function.CONTROLLER_TIMING: ControllerTiming,
    Function.POSITION_FIX: PositionFix,
    Function.SETPOINT: Setpoint,
    Function.TARGET_POINT: TargetPoint,
}

# DBC message name (or name prefix before "_<instance>") of each function.
DBC_NAMES: dict[Function, str] = {
    Function.ESTOP: "EStop",
    Function.TORQUE_CMD: "TorqueCmd",
    Function.ARM_CMD: "ArmCmd",
    Function.ENCODER: "Encoder",
    Function.IMU_GYRO: "ImuGyro",
    Function.IMU_ACCEL: "ImuAccel",
    Function.IMU_MAG: "ImuMag",
    Function.STEP: "Step",
    Function.STEP_DONE: "StepDone",
    Function.MOTOR_STATUS: "MotorStatus",
    Function.CONTROLLER_STATUS: "ControllerStatus",
    Function.CONTROLLER_TIMING: "ControllerTiming",
    Function.POSITION_FIX: "PositionFix",
    Function.SETPOINT: "Setpoint",
    Function.TARGET_POINT: "TargetPoint",
}

# Value fields after (node, counter): (field, DBC signal, enum returned or None).
FIELDS: dict[Function, tuple[tuple[str, str, type | None], ...]] = {
    Function.ESTOP: (("reason", "Reason", FaultReason),),
    Function.TORQUE_CMD: (("mode", "Mode", TorqueMode), ("torque_nm", "Torque", None)),
    Function.ARM_CMD: (("command", "Command", ArmCommand),),
    Function.ENCODER: (("angle_rad", "Angle", None), ("velocity_rad_s", "Velocity", None)),
    Function.IMU_GYRO: (("status", "Status", None), ("wx", "GyroX", None),
                        ("wy", "GyroY", None), ("wz", "GyroZ", None)),
    Function.IMU_ACCEL: (("status", "Status", None), ("ax", "AccelX", None),
                         ("ay", "AccelY", None), ("az", "AccelZ", None)),
    Function.IMU_MAG: (("status", "Status", None), ("mx", "MagX", None),
                       ("my", "MagY", None), ("mz", "MagZ", None)),
    Function.STEP: (("step_index", "StepIndex", None), ("virtual_time_us", "VirtualTime", None)),
    Function.STEP_DONE: (("status", "Status", StepStatus), ("step_index", "StepIndex", None)),
    Function.MOTOR_STATUS: (("state", "State", MotorState), ("fault", "Fault", MotorFault),
                            ("torque_nm", "Torque", None), ("current_a", "Current", None),
                            ("bus_voltage_v", "BusVoltage", None)),
    Function.CONTROLLER_STATUS: (("state", "State", ControllerState),
                                 ("fault_reason", "FaultReason", FaultReason),
                                 ("fault_detail", "FaultDetail", None),
                                 ("overruns", "Overruns", None),
                                 ("frames_rejected", "FramesRejected", None),
                                 ("degraded", "Degraded", None)),
    Function.CONTROLLER_TIMING: (("compute_p50_us", "ComputeP50", None),
                                 ("compute_p99_us", "ComputeP99", None),
                                 ("compute_max_us", "ComputeMax", None),
                                 ("jitter_max_us", "JitterMax", None)),
    Function.POSITION_FIX: (("quality", "Quality", None), ("x_m", "X", None),
                            ("y_m", "Y", None), ("age_s", "Age", None),
                            ("heading_valid", "HeadingValid", None),
                            ("heading_rad", "Heading", None)),
    Function.SETPOINT: (("mode", "Mode", None), ("vx", "Vx", None), ("vy", "Vy", None)),
    Function.TARGET_POINT: (("speed", "Speed", None), ("x_m", "X", None), ("y_m", "Y", None)),
}
