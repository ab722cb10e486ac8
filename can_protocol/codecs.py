"""Hot-path payload codecs, generated from ``sphere.dbc`` when this module is imported.

Stateless: the decoders check DLC, CRC, range and finiteness (raising
:class:`~can_protocol.errors.FrameRejected`), not the alive counter, which needs the
stream's history (:class:`~can_protocol.receiver.Receiver`). The encoders raise
:class:`~can_protocol.errors.EncodeError` for NaN/Inf, out-of-range values and
undefined codes.

>>> data = encode_torque_cmd(2, 1.25, counter=7)
>>> decode_torque_cmd(2, data)
TorqueCmd(node=2, counter=7, mode=<TorqueMode.TORQUE: 1>, torque_nm=1.25)
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from can_protocol.codegen import Codec, build_codec
from can_protocol.dbc import layouts
from can_protocol.enums import StepStatus, TorqueMode
from can_protocol.errors import EncodeError
from can_protocol.frames import (
    FRAME_TYPES,
    Encoder,
    Frame,
    ImuAccel,
    ImuGyro,
    Step,
    StepDone,
    TorqueCmd,
)
from can_protocol.ids import Function

__all__ = [
    "CODECS",
    "decode_encoder",
    "decode_imu_accel",
    "decode_imu_gyro",
    "decode_payload",
    "decode_step",
    "decode_step_done",
    "decode_torque_cmd",
    "encode_encoder",
    "encode_imu_accel",
    "encode_imu_gyro",
    "encode_payload",
    "encode_step",
    "encode_step_done",
    "encode_torque_cmd",
    "signal_range",
]

_LAYOUTS = layouts()
CODECS: dict[Function, Codec] = {f: build_codec(layout) for f, layout in _LAYOUTS.items()}

_DECODE: dict[Function, Callable[[int, Any], Any]] = {f: c.decode for f, c in CODECS.items()}
_FUNCTION_OF: dict[type, Function] = {cls: f for f, cls in FRAME_TYPES.items()}

_dec_torque = CODECS[Function.TORQUE_CMD].decode
_enc_torque = CODECS[Function.TORQUE_CMD].encode
_dec_encoder = CODECS[Function.ENCODER].decode
_enc_encoder = CODECS[Function.ENCODER].encode
_dec_gyro = CODECS[Function.IMU_GYRO].decode
_enc_gyro = CODECS[Function.IMU_GYRO].encode
_dec_accel = CODECS[Function.IMU_ACCEL].decode
_enc_accel = CODECS[Function.IMU_ACCEL].encode
_dec_step = CODECS[Function.STEP].decode
_enc_step = CODECS[Function.STEP].encode
_dec_step_done = CODECS[Function.STEP_DONE].decode
_enc_step_done = CODECS[Function.STEP_DONE].encode


def signal_range(function: Function, signal: str) -> tuple[float, float]:
    """The DBC's ``[minimum, maximum]`` of ``signal`` in the frames of ``function``
    (what the codecs encode; a value outside raises :class:`EncodeError`).

    >>> signal_range(Function.TORQUE_CMD, "Torque")
    (-30, 30)
    """
    for sig in _LAYOUTS[function].signals:
        if sig.name == signal:
            return sig.minimum, sig.maximum
    raise KeyError(f"{function.name} has no signal {signal!r}")


def encode_torque_cmd(node: int, torque_nm: float, counter: int,
                      mode: TorqueMode = TorqueMode.TORQUE) -> bytes:
    """TorqueCmd payload (4 bytes) to motor controller ``node``; torque [N m]."""
    return _enc_torque(node, counter, mode, torque_nm)


def decode_torque_cmd(node: int, data: bytes) -> TorqueCmd:
    """Check and decode a TorqueCmd payload addressed to ``node``."""
    return _dec_torque(node, data)


def encode_encoder(node: int, angle_rad: float, velocity_rad_s: float, counter: int) -> bytes:
    """Encoder payload (6 bytes) of motor controller ``node``: q [rad], q' [rad/s]."""
    return _enc_encoder(node, counter, angle_rad, velocity_rad_s)


def decode_encoder(node: int, data: bytes) -> Encoder:
    """Check and decode an Encoder payload of motor controller ``node``."""
    return _dec_encoder(node, data)


def encode_imu_gyro(node: int, wx: float, wy: float, wz: float, counter: int,
                    status: int = 0) -> bytes:
    """ImuGyro payload (8 bytes): angular rate in the IMU frame [rad/s]."""
    return _enc_gyro(node, counter, status, wx, wy, wz)


def decode_imu_gyro(node: int, data: bytes) -> ImuGyro:
    """Check and decode an ImuGyro payload of IMU ``node``."""
    return _dec_gyro(node, data)


def encode_imu_accel(node: int, ax: float, ay: float, az: float, counter: int,
                     status: int = 0) -> bytes:
    """ImuAccel payload (8 bytes): specific force in the IMU frame [m/s^2]."""
    return _enc_accel(node, counter, status, ax, ay, az)


def decode_imu_accel(node: int, data: bytes) -> ImuAccel:
    """Check and decode an ImuAccel payload of IMU ``node``."""
    return _dec_accel(node, data)


def encode_step(node: int, step_index: int, virtual_time_us: int, counter: int) -> bytes:
    """Step payload (8 bytes) from bench ``node``; the index is taken modulo 65536."""
    return _enc_step(node, counter, step_index & 0xFFFF, virtual_time_us)


def decode_step(node: int, data: bytes) -> Step:
    """Check and decode a Step payload of bench ``node``."""
    return _dec_step(node, data)


def encode_step_done(node: int, step_index: int, counter: int,
                     status: StepStatus = StepStatus.OK) -> bytes:
    """StepDone payload (4 bytes) from controller ``node``; index taken modulo 65536."""
    return _enc_step_done(node, counter, status, step_index & 0xFFFF)


def decode_step_done(node: int, data: bytes) -> StepDone:
    """Check and decode a StepDone payload of controller ``node``."""
    return _dec_step_done(node, data)


def encode_payload(frame: Frame, check: bool = True) -> bytes:
    """Payload of any frame tuple, with its own ``node`` and ``counter``.

    ``check=False`` skips the range and value-table checks (fault injection); values
    are then rounded and clipped to the raw bit width, NaN/Inf still raise EncodeError.
    """
    function = _FUNCTION_OF.get(type(frame))
    if function is None:
        raise EncodeError(f"not a frame of the contract: {frame!r}")
    return CODECS[function].encode(*frame, check=check)


def decode_payload(function: Function, node: int, data: bytes) -> Frame:
    """Check (DLC, CRC, range, finite; not the counter) and decode any payload."""
    return _DECODE[function](node, data)
