"""The CAN bus contract of the sphere robot: DBC, E2E protection, fast codecs, bus load.

``sphere.dbc`` is the contract; the codecs are generated from it at import. See
``can_protocol/README.md`` for the messages and the API. This package imports nothing
of the rest of the project.
"""

from __future__ import annotations

from can_protocol.budget import busload
from can_protocol.codecs import (
    decode_encoder,
    decode_imu_accel,
    decode_imu_gyro,
    decode_payload,
    decode_step,
    decode_step_done,
    decode_torque_cmd,
    encode_encoder,
    encode_imu_accel,
    encode_imu_gyro,
    encode_payload,
    encode_step,
    encode_step_done,
    encode_torque_cmd,
)
from can_protocol.dbc import DBC_PATH, load_database, render_dbc
from can_protocol.dispatch import Dispatcher
from can_protocol.e2e import crc8_h2f, e2e_crc
from can_protocol.enums import (
    ArmCommand,
    ControllerState,
    FaultReason,
    MotorFault,
    MotorState,
    StepStatus,
    TorqueMode,
)
from can_protocol.errors import EncodeError, FrameRejected, RejectReason
from can_protocol.frames import (
    FRAME_TYPES,
    ArmCmd,
    ControllerStatus,
    ControllerTiming,
    Encoder,
    EStop,
    Frame,
    ImuAccel,
    ImuGyro,
    ImuMag,
    MotorStatus,
    PositionFix,
    Setpoint,
    Step,
    StepDone,
    TargetPoint,
    TorqueCmd,
    fix_quality,
    fix_std_m,
)
from can_protocol.ids import (
    BusConfig,
    Function,
    data_id,
    frame_id,
    id_table,
    priority_violations,
    split_frame_id,
)
from can_protocol.receiver import Receiver
from can_protocol.routing import Router
from can_protocol.sender import Sender

__all__ = [
    "DBC_PATH",
    "FRAME_TYPES",
    "ArmCmd",
    "ArmCommand",
    "BusConfig",
    "ControllerState",
    "ControllerStatus",
    "ControllerTiming",
    "Setpoint",
    "TargetPoint",
    "Dispatcher",
    "EStop",
    "EncodeError",
    "Encoder",
    "FaultReason",
    "Frame",
    "FrameRejected",
    "Function",
    "ImuAccel",
    "ImuGyro",
    "ImuMag",
    "MotorFault",
    "MotorState",
    "MotorStatus",
    "PositionFix",
    "Receiver",
    "Router",
    "RejectReason",
    "Sender",
    "Step",
    "StepDone",
    "StepStatus",
    "TorqueCmd",
    "TorqueMode",
    "busload",
    "crc8_h2f",
    "data_id",
    "decode_encoder",
    "decode_imu_accel",
    "decode_imu_gyro",
    "decode_payload",
    "decode_step",
    "decode_step_done",
    "decode_torque_cmd",
    "e2e_crc",
    "encode_encoder",
    "encode_imu_accel",
    "encode_imu_gyro",
    "encode_payload",
    "encode_step",
    "encode_step_done",
    "encode_torque_cmd",
    "fix_quality",
    "fix_std_m",
    "frame_id",
    "id_table",
    "load_database",
    "priority_violations",
    "render_dbc",
    "split_frame_id",
]
