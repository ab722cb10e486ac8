"""CubeMars AK actuators (T-Motor) in MIT mode: the command, the reply, the special frames
and the ranges of each model.

This is the bus contract both the controller's CubeMars family and the bench's CubeMars
emulator use (docs/drives.md; the protocol is CubeMars' AK series driver manual, ch. 5.3,
"MIT mode communication protocol"). It imports nothing of the rest of the project.

**Frames**: classic CAN, 11-bit ids, 8 data bytes, big-endian bit packing. A command goes
to the motor's CAN id: position ``p`` uint16 (bytes 0-1), velocity ``v`` uint12 (byte 2 and
the high nibble of byte 3), ``Kp`` uint12 (low nibble of byte 3 and byte 4), ``Kd`` uint12
(byte 5 and the high nibble of byte 6), feed-forward torque ``t_ff`` uint12 (low nibble of
byte 6 and byte 7); the drive applies ``t = Kp (p - p_meas) + Kd (v - v_meas) + t_ff``
at the output shaft. The drive answers every frame it takes with one reply on the master
id: byte 0 the motor id, position uint16 (bytes 1-2), velocity uint12 (byte 3 and the
high nibble of byte 4), torque uint12 (low nibble of byte 4 and byte 5), then, in the 8-byte
form, the temperature [deg C] (byte 6) and the error code (byte 7).

**Linear maps** over a model's ranges: decode ``x = u (x_max - x_min) / (2^bits - 1) +
x_min`` (the drive's and every implementation's map); encode clamps ``x`` to
``[x_min, x_max]`` and rounds ``(x - x_min) (2^bits - 1) / (x_max - x_min)`` to the nearest
count (half counts up), so that a decoded command is within half a count of the value
meant. The drive's own rounding when it encodes a reply is not documented: the emulator
uses the same rounding.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import can

__all__ = [
    "Ranges", "MODELS", "ERROR_NAMES", "ENTER_MOTOR_MODE", "EXIT_MOTOR_MODE", "SET_ZERO",
    "SPECIAL", "Command", "Reply", "float_to_uint", "uint_to_float", "pack_command",
    "unpack_command", "pack_reply", "unpack_reply", "TorqueCommand", "error_name",
    "message", "wrap_position", "KP_MAX", "KD_MAX", "Unwrap",
]

KP_MAX = 500.0
KD_MAX = 5.0


class Ranges(NamedTuple):
    """One model's MIT-mode ranges (symmetric about 0; Kp over [0, 500], Kd over [0, 5]
    on every model) and its gear ratio. Position [rad] and velocity [rad/s] are of the
    output shaft, torque [N m] at the output shaft."""

    p_max: float
    v_max: float
    t_max: float
    gear_ratio: float


#: The AK series' MIT-mode ranges (the manual's table, as DRIVES.md §4 lists it).
MODELS: dict[str, Ranges] = {
    "AK80-9": Ranges(12.5, 50.0, 18.0, 9.0),
    "AK60-6": Ranges(12.5, 50.0, 15.0, 6.0),
    "AK70-10": Ranges(12.5, 50.0, 25.0, 10.0),
    "AK80-6": Ranges(12.5, 76.0, 12.0, 6.0),
    "AK10-9": Ranges(12.5, 50.0, 65.0, 9.0),
    "AK80-64": Ranges(12.5, 8.0, 144.0, 80.0),
}

#: The reply's error code (byte 7 of the 8-byte reply); 0 is no error.
ERROR_NAMES: dict[int, str] = {
    1: "OVER_TEMPERATURE", 2: "OVER_CURRENT", 3: "OVER_VOLTAGE", 4: "UNDER_VOLTAGE",
    5: "ENCODER_FAULT", 6: "PHASE_CURRENT_UNBALANCE",
}

ENTER_MOTOR_MODE = b"\xff" * 7 + b"\xfc"
EXIT_MOTOR_MODE = b"\xff" * 7 + b"\xfd"
#: sets the present position as zero; the drive is silent for about a second after it
SET_ZERO = b"\xff" * 7 + b"\xfe"
SPECIAL = frozenset((ENTER_MOTOR_MODE, EXIT_MOTOR_MODE, SET_ZERO))


class Command(NamedTuple):
    """A command's decoded values (output shaft: rad, rad/s, N m/rad, N m s/rad, N m)."""

    position: float
    velocity: float
    kp: float
    kd: float
    torque: float


class Reply(NamedTuple):
    """A reply's decoded values; ``temperature`` and ``error`` are None in the 6-byte form."""

    motor_id: int
    position: float     # [rad], output shaft, within +-p_max
    velocity: float     # [rad/s]
    torque: float       # [N m]
    temperature: int | None
    error: int | None


def float_to_uint(x: float, x_min: float, x_max: float, bits: int) -> int:
    """``x`` clamped to ``[x_min, x_max]`` as the nearest of ``2^bits`` counts over it;
    a non-finite ``x`` is a ValueError."""
    if not math.isfinite(x):
        raise ValueError(f"MIT-mode value must be finite, got {x!r}")
    top = (1 << bits) - 1
    x = x_min if x < x_min else x_max if x > x_max else x
    return int((x - x_min) * top / (x_max - x_min) + 0.5)


def uint_to_float(u: int, x_min: float, x_max: float, bits: int) -> float:
    """The value of count ``u`` over ``[x_min, x_max]``."""
    return u * (x_max - x_min) / ((1 << bits) - 1) + x_min


def pack_command(position: float, velocity: float, kp: float, kd: float, torque: float,
                 ranges: Ranges) -> bytes:
    """The 8 data bytes of a command."""
    p = float_to_uint(position, -ranges.p_max, ranges.p_max, 16)
    v = float_to_uint(velocity, -ranges.v_max, ranges.v_max, 12)
    kp_u = float_to_uint(kp, 0.0, KP_MAX, 12)
    kd_u = float_to_uint(kd, 0.0, KD_MAX, 12)
    t = float_to_uint(torque, -ranges.t_max, ranges.t_max, 12)
    return bytes((p >> 8, p & 0xFF, v >> 4, (v & 0xF) << 4 | kp_u >> 8, kp_u & 0xFF,
                  kd_u >> 4, (kd_u & 0xF) << 4 | t >> 8, t & 0xFF))


def unpack_command(data: bytes, ranges: Ranges) -> Command:
    """The values of a command's 8 data bytes (not one of :data:`SPECIAL`)."""
    if len(data) != 8:
        raise ValueError(f"an MIT-mode command has 8 bytes, got {len(data)}")
    b0, b1, b2, b3, b4, b5, b6, b7 = data
    return Command(uint_to_float(b0 << 8 | b1, -ranges.p_max, ranges.p_max, 16),
                   uint_to_float(b2 << 4 | b3 >> 4, -ranges.v_max, ranges.v_max, 12),
                   uint_to_float((b3 & 0xF) << 8 | b4, 0.0, KP_MAX, 12),
                   uint_to_float(b5 << 4 | b6 >> 4, 0.0, KD_MAX, 12),
                   uint_to_float((b6 & 0xF) << 8 | b7, -ranges.t_max, ranges.t_max, 12))


def pack_reply(motor_id: int, position: float, velocity: float, torque: float,
               temperature: int, error: int, ranges: Ranges) -> bytes:
    """The 8 data bytes of a reply (temperature [deg C] and error code as one byte each)."""
    if not 0 <= motor_id <= 0xFF:
        raise ValueError(f"motor id must be in 0..255, got {motor_id!r}")
    p = float_to_uint(position, -ranges.p_max, ranges.p_max, 16)
    v = float_to_uint(velocity, -ranges.v_max, ranges.v_max, 12)
    t = float_to_uint(torque, -ranges.t_max, ranges.t_max, 12)
    temp = 0 if temperature < 0 else 0xFF if temperature > 0xFF else int(temperature)
    return bytes((motor_id, p >> 8, p & 0xFF, v >> 4, (v & 0xF) << 4 | t >> 8, t & 0xFF,
                  temp, error & 0xFF))


def unpack_reply(data: bytes, ranges: Ranges) -> Reply:
    """The values of a reply of 6 or 8 bytes; another length is a ValueError."""
    n = len(data)
    if n != 8 and n != 6:
        raise ValueError(f"an MIT-mode reply has 6 or 8 bytes, got {n}")
    p_max, v_max, t_max = ranges.p_max, ranges.v_max, ranges.t_max
    b4 = data[4]
    return Reply(data[0],
                 (data[1] << 8 | data[2]) * (2.0 * p_max) / 65535 - p_max,
                 (data[3] << 4 | b4 >> 4) * (2.0 * v_max) / 4095 - v_max,
                 ((b4 & 0xF) << 8 | data[5]) * (2.0 * t_max) / 4095 - t_max,
                 data[6] if n == 8 else None, data[7] if n == 8 else None)


class TorqueCommand:
    """Pure torque control on one model: position and velocity 0, Kp = Kd = 0, and the
    feed-forward torque; bytes 0-5 and the high nibble of byte 6 are the same every
    period and built once."""

    def __init__(self, ranges: Ranges) -> None:
        self.ranges = ranges
        self.head = pack_command(0.0, 0.0, 0.0, 0.0, 0.0, ranges)[:6]
        self._t_max = ranges.t_max
        self._span = 2.0 * ranges.t_max

    def data(self, torque_nm: float) -> bytes:
        """The frame's data for ``torque_nm`` [N m, output shaft] (clamped to the model's
        range; NaN is 0)."""
        t_max = self._t_max
        x = t_max if torque_nm > t_max else -t_max if torque_nm < -t_max else (
            torque_nm if torque_nm == torque_nm else 0.0)
        # float_to_uint's arithmetic in its order: the same count for every torque
        u = int((x + t_max) * 4095 / self._span + 0.5)
        return self.head + bytes((u >> 8, u & 0xFF))


def error_name(code: int) -> str:
    """The name of a reply's error code (``ERROR_<code>`` when unknown)."""
    return ERROR_NAMES.get(code, f"ERROR_{code}")


def wrap_position(position: float, p_max: float) -> float:
    """``position`` [rad] as the drive reports it: wrapped into ``[-p_max, p_max)``
    (a period of ``2 p_max``)."""
    span = 2.0 * p_max
    return (position + p_max) % span - p_max


class Unwrap:
    """The multi-turn position [rad] from the replies' wrapped ones: a step of more than
    half the range between two replies is the position passing ``+-p_max`` (at the
    drives' velocity limits a period moves the shaft far less than that)."""

    __slots__ = ("span", "raw", "wraps")

    def __init__(self, p_max: float) -> None:
        self.span = 2.0 * p_max
        self.raw: float | None = None
        self.wraps = 0

    def __call__(self, position: float) -> float:
        prev = self.raw
        if prev is not None:
            step = position - prev
            if step > 0.5 * self.span:
                self.wraps -= 1
            elif step < -0.5 * self.span:
                self.wraps += 1
        self.raw = position
        return position + self.wraps * self.span


def message(arbitration_id: int, data: bytes, *, timestamp: float = 0.0) -> can.Message:
    """A classic 11-bit data frame."""
    return can.Message(timestamp, arbitration_id, False, False, False, None, len(data),
                       bytearray(data))
