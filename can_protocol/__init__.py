"""The CAN bus contract of the sphere robot: DBC, E2E protection, fast codecs, bus load.

``sphere.dbc`` is the contract; the codecs are generated from it when first used. See
``can_protocol/README.md`` for the messages and the API. This package imports nothing
of the rest of the project.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

#: where each public name lives: a submodule is imported the first time one of its names
#: is used (PEP 562), so that a tool importing one part (the process shell, the
#: recording, the trace files) does not generate every codec from the DBC first
_LOCATION: dict[str, str] = {
    "busload": "can_protocol.budget",
    "decode_encoder": "can_protocol.codecs",
    "decode_imu_accel": "can_protocol.codecs",
    "decode_imu_gyro": "can_protocol.codecs",
    "decode_payload": "can_protocol.codecs",
    "decode_step": "can_protocol.codecs",
    "decode_step_done": "can_protocol.codecs",
    "decode_torque_cmd": "can_protocol.codecs",
    "encode_encoder": "can_protocol.codecs",
    "encode_imu_accel": "can_protocol.codecs",
    "encode_imu_gyro": "can_protocol.codecs",
    "encode_payload": "can_protocol.codecs",
    "encode_step": "can_protocol.codecs",
    "encode_step_done": "can_protocol.codecs",
    "encode_torque_cmd": "can_protocol.codecs",
    "DBC_PATH": "can_protocol.dbc",
    "load_database": "can_protocol.dbc",
    "render_dbc": "can_protocol.dbc",
    "Dispatcher": "can_protocol.dispatch",
    "crc8_h2f": "can_protocol.e2e",
    "e2e_crc": "can_protocol.e2e",
    "ArmCommand": "can_protocol.enums",
    "ControllerState": "can_protocol.enums",
    "FaultReason": "can_protocol.enums",
    "MotorFault": "can_protocol.enums",
    "MotorState": "can_protocol.enums",
    "StepStatus": "can_protocol.enums",
    "TorqueMode": "can_protocol.enums",
    "EncodeError": "can_protocol.errors",
    "FrameRejected": "can_protocol.errors",
    "RejectReason": "can_protocol.errors",
    "ArmCmd": "can_protocol.frames",
    "ControllerStatus": "can_protocol.frames",
    "ControllerTiming": "can_protocol.frames",
    "EStop": "can_protocol.frames",
    "Encoder": "can_protocol.frames",
    "FRAME_TYPES": "can_protocol.frames",
    "Frame": "can_protocol.frames",
    "ImuAccel": "can_protocol.frames",
    "ImuGyro": "can_protocol.frames",
    "ImuMag": "can_protocol.frames",
    "MotorStatus": "can_protocol.frames",
    "PositionFix": "can_protocol.frames",
    "Setpoint": "can_protocol.frames",
    "Step": "can_protocol.frames",
    "StepDone": "can_protocol.frames",
    "TargetPoint": "can_protocol.frames",
    "TorqueCmd": "can_protocol.frames",
    "fix_quality": "can_protocol.frames",
    "fix_std_m": "can_protocol.frames",
    "BusConfig": "can_protocol.ids",
    "Function": "can_protocol.ids",
    "data_id": "can_protocol.ids",
    "frame_id": "can_protocol.ids",
    "id_table": "can_protocol.ids",
    "priority_violations": "can_protocol.ids",
    "split_frame_id": "can_protocol.ids",
    "Receiver": "can_protocol.receiver",
    "Router": "can_protocol.routing",
    "Sender": "can_protocol.sender",
}

if TYPE_CHECKING:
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


def __getattr__(name: str) -> Any:
    module = _LOCATION.get(name)
    if module is None:
        raise AttributeError(f"module 'can_protocol' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
