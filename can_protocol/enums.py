"""Enumerated signal values; names and codes equal the DBC's value tables (VAL_)."""

from __future__ import annotations

import enum

__all__ = [
    "ArmCommand",
    "ControllerState",
    "FaultReason",
    "MotorFault",
    "MotorState",
    "StepStatus",
    "TorqueMode",
]


class TorqueMode(enum.IntEnum):
    """TorqueCmd.Mode: IDLE = zero torque (coast), TORQUE = apply the set point."""

    IDLE = 0
    TORQUE = 1


class ArmCommand(enum.IntEnum):
    """ArmCmd.Command, addressed to the node in the frame id."""

    DISARM = 0
    ARM = 1
    CLEAR_FAULT = 2
    RELEASE_ESTOP = 3


class MotorState(enum.IntEnum):
    """MotorStatus.State."""

    DISARMED = 0
    ARMED = 1
    FAULT = 2
    ESTOP = 3


class MotorFault(enum.IntEnum):
    """MotorStatus.Fault: latched motor-controller fault code."""

    NONE = 0
    WATCHDOG = 1
    ESTOP = 2
    OVER_CURRENT = 3
    OVER_VOLTAGE = 4
    UNDER_VOLTAGE = 5
    OVER_TEMPERATURE = 6
    ENCODER = 7
    E2E = 8
    DRIVER = 9
    OTHER = 255


class ControllerState(enum.IntEnum):
    """ControllerStatus.State (the controller core's state strings, upper-cased).

    HOLDING is ``running`` on the operator's setpoints with no live setpoint: braking to
    rest or at rest within the path limits (not a fault; the next setpoint is RUNNING)."""

    BOOT = 0
    WAITING_FOR_SENSORS = 1
    READY = 2
    ARMED = 3
    RUNNING = 4
    FAULT = 5
    ESTOP = 6
    HOLDING = 7


class FaultReason(enum.IntEnum):
    """ControllerStatus.FaultReason and EStop.Reason."""

    NONE = 0
    ESTOP = 1
    SENSOR_STALE = 2
    E2E = 3
    ESTIMATOR_NONFINITE = 4
    LAW_NONFINITE = 5
    SINGULARITY = 6
    BUS_ERROR = 7
    OVERRUN = 8
    MOTOR_FAULT = 9
    LOCKSTEP = 10
    OPERATOR = 11
    AUTH = 12
    OTHER = 255


class StepStatus(enum.IntEnum):
    """StepDone.Status: OK, or FAULT (the controller is faulted and sent zero torque)."""

    OK = 0
    FAULT = 1
