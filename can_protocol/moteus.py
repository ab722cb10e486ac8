"""moteus (mjbots) on CAN FD: ids, the register subframes, resolutions and scaling.

This is the bus contract both the controller's moteus family and the bench's moteus
emulator use (docs/drives.md; the protocol is mjbots' ``docs/protocol/can.md`` and
``registers.md``). It imports nothing of the rest of the project.

**Ids** (29-bit extended): ``prefix << 16 | source << 8 | 0x8000 * reply_required |
destination``; destination 0x7F is broadcast; a servo's reply has source = the servo,
destination = the host, no reply bit.

**Subframes** (one frame holds several, in order): a register block is one byte
``base | resolution << 2 | count`` (base 0x00 write, 0x10 read, 0x20 reply; resolution
0 int8, 1 int16, 2 int32, 3 float32; count 1..3 in the low two bits, or 0 and the count
as a following byte), the start register as a varuint (7 bits a byte, low first, bit 7
= more), then, for write and reply blocks, ``count`` little-endian values of the
resolution for consecutive registers. 0x30 / 0x31 are a write / read error (varuint
register, varuint error code); 0x50 is a no-op, the padding of an FD frame to its DLC.

**Scaling**: a register's physical value is ``raw * scale[resolution]`` (float32: the
value itself). Encoding divides by the scale, saturates to the integer range and
truncates toward zero (``int()``, as the moteus library and firmware do); a non-finite
value is the resolution's most negative integer, which decodes as NaN.
"""

from __future__ import annotations

import enum
import math
import struct
from typing import NamedTuple

import can

__all__ = [
    "INT8", "INT16", "INT32", "F32", "WRITE", "READ", "REPLY", "WRITE_ERROR", "READ_ERROR",
    "NOP", "BROADCAST", "Register", "Mode", "FAULT_NAMES", "SCALES", "arbitration_id",
    "split_id", "varuint", "block_header", "write_block", "read_block", "to_raw", "from_raw",
    "Subframe", "parse", "pad_fd", "fd_length", "fault_name", "mode_name", "QUERY", "STOP",
    "State", "reply_data", "parse_state", "TorqueCommand", "parse_torque_command", "message",
    "FD_LENGTHS",
]

INT8, INT16, INT32, F32 = 0, 1, 2, 3
WRITE, READ, REPLY = 0x00, 0x10, 0x20
WRITE_ERROR, READ_ERROR, NOP = 0x30, 0x31, 0x50
BROADCAST = 0x7F
_FMT = ("b", "h", "i", "f")
_STRUCTS = tuple(struct.Struct("<" + f) for f in _FMT)
_SIZES = (1, 2, 4, 4)
_MAX = (127, 32767, 2147483647)
_NAN_RAW = (-128, -32768, -2147483648)
FD_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)


class Register(enum.IntEnum):
    """The registers this project reads or writes (moteus ``registers.md``)."""

    MODE = 0x000
    POSITION = 0x001
    VELOCITY = 0x002
    TORQUE = 0x003
    Q_CURRENT = 0x004
    VOLTAGE = 0x00D
    TEMPERATURE = 0x00E
    FAULT = 0x00F
    COMMAND_POSITION = 0x020
    COMMAND_VELOCITY = 0x021
    COMMAND_FEEDFORWARD_TORQUE = 0x022
    COMMAND_KP_SCALE = 0x023
    COMMAND_KD_SCALE = 0x024
    COMMAND_POSITION_MAX_TORQUE = 0x025
    COMMAND_STOP_POSITION = 0x026
    COMMAND_TIMEOUT = 0x027


class Mode(enum.IntEnum):
    """Register 0x000 (moteus ``Mode``); 2..4 are the steps of entering a control mode."""

    STOPPED = 0
    FAULT = 1
    ENABLING = 2
    CALIBRATING = 3
    CALIBRATION_COMPLETE = 4
    PWM = 5
    VOLTAGE = 6
    VOLTAGE_FOC = 7
    VOLTAGE_DQ = 8
    CURRENT = 9
    POSITION = 10
    TIMEOUT = 11
    ZERO_VELOCITY = 12
    STAY_WITHIN = 13
    MEASURE_IND = 14
    BRAKE = 15


#: Register 0x00f, the fault code in mode 1 (moteus ``fw/error.h``).
FAULT_NAMES: dict[int, str] = {
    32: "CALIBRATION_FAULT", 33: "MOTOR_DRIVER_FAULT", 34: "OVER_VOLTAGE",
    35: "ENCODER_FAULT", 36: "MOTOR_NOT_CONFIGURED", 37: "PWM_CYCLE_OVERRUN",
    38: "OVER_TEMPERATURE", 39: "START_OUTSIDE_LIMIT", 40: "UNDER_VOLTAGE",
    41: "CONFIG_CHANGED", 42: "THETA_INVALID", 43: "POSITION_INVALID",
    44: "DRIVER_ENABLE_FAULT", 45: "STOP_POSITION_DEPRECATED", 46: "TIMING_VIOLATION",
}

_POS = (0.01, 0.0001, 0.00001)
_VEL = (0.1, 0.00025, 0.00001)
_TORQUE = (0.5, 0.01, 0.001)
_SCALE_1 = (1.0 / 127.0, 1.0 / 32767.0, 1.0 / 2147483647.0)
_TIME = (0.01, 0.001, 0.000001)
_UNIT = (1, 1, 1)
#: int8 / int16 / int32 scale of each register (moteus ``registers.md``); a register
#: not listed is a plain integer (scale 1, no NaN).
SCALES: dict[int, tuple[float, float, float]] = {
    Register.POSITION: _POS, Register.VELOCITY: _VEL, Register.TORQUE: _TORQUE,
    Register.Q_CURRENT: (1.0, 0.1, 0.001), Register.VOLTAGE: (0.5, 0.1, 0.001),
    Register.TEMPERATURE: (1.0, 0.1, 0.001),
    Register.COMMAND_POSITION: _POS, Register.COMMAND_VELOCITY: _VEL,
    Register.COMMAND_FEEDFORWARD_TORQUE: _TORQUE, Register.COMMAND_KP_SCALE: _SCALE_1,
    Register.COMMAND_KD_SCALE: _SCALE_1, Register.COMMAND_POSITION_MAX_TORQUE: _TORQUE,
    Register.COMMAND_STOP_POSITION: _POS, Register.COMMAND_TIMEOUT: _TIME,
}


def arbitration_id(destination: int, source: int = 0, *, reply: bool = False,
                   prefix: int = 0) -> int:
    """``prefix << 16 | source << 8 | 0x8000 * reply | destination``."""
    if not 0 <= destination <= 0x7F or not 0 <= source <= 0x7F:
        raise ValueError(f"moteus ids must be in 0..127, got destination {destination!r}, "
                         f"source {source!r}")
    if not 0 <= prefix <= 0x1FFF:
        raise ValueError(f"moteus CAN prefix must be in 0..0x1FFF, got {prefix!r}")
    return prefix << 16 | source << 8 | (0x8000 if reply else 0) | destination


def split_id(arbitration_id: int) -> tuple[int, int, int, bool]:
    """(prefix, source, destination, reply_required) of a moteus frame id."""
    return (arbitration_id >> 16 & 0x1FFF, arbitration_id >> 8 & 0x7F, arbitration_id & 0x7F,
            bool(arbitration_id & 0x8000))


def varuint(value: int) -> bytes:
    """``value`` as a varuint (7 bits a byte, least significant first)."""
    if value < 0:
        raise ValueError(f"a varuint is >= 0, got {value!r}")
    out = bytearray()
    while True:
        byte = value & 0x7F
        value >>= 7
        out.append(byte | (0x80 if value else 0))
        if not value:
            return bytes(out)


def block_header(base: int, resolution: int, start: int, count: int) -> bytes:
    """The header of a register block: the command byte (count in its low two bits when
    1..3, else a count byte) and the start register."""
    if not 1 <= count <= 127:
        raise ValueError(f"register count must be in 1..127, got {count!r}")
    head = base | resolution << 2
    if count <= 3:
        return bytes((head | count,)) + varuint(start)
    return bytes((head, count)) + varuint(start)


def to_raw(value: float, register: int, resolution: int) -> int | float:
    """The raw value of ``value`` [physical units] in ``register`` at ``resolution``."""
    if resolution == F32:
        return float(value)
    scale = SCALES.get(register)
    if scale is None:
        if not math.isfinite(value):
            raise ValueError(f"register 0x{register:03x} holds an integer, got {value!r}")
        v = int(value)
    elif not math.isfinite(value):
        return _NAN_RAW[resolution]
    else:
        v = value / scale[resolution]
    m = _MAX[resolution]
    return int(-m if v < -m else m if v > m else v)


def from_raw(raw: int | float, register: int, resolution: int) -> int | float:
    """The physical value of ``raw`` (a scaled register's most negative integer is NaN)."""
    if resolution == F32:
        return raw
    scale = SCALES.get(register)
    if scale is None:
        return int(raw)
    if raw == _NAN_RAW[resolution]:
        return math.nan
    return raw * scale[resolution]


def write_block(base: int, resolution: int, start: int, values: list[float]) -> bytes:
    """A write (``base`` 0x00) or reply (0x20) block of physical ``values`` for the
    registers ``start, start + 1, ...``."""
    pack = _STRUCTS[resolution].pack
    body = b"".join(pack(to_raw(v, start + i, resolution)) for i, v in enumerate(values))
    return block_header(base, resolution, start, len(values)) + body


def read_block(resolution: int, start: int, count: int) -> bytes:
    """A read request of ``count`` registers from ``start`` at ``resolution``."""
    return block_header(READ, resolution, start, count)


class Subframe(NamedTuple):
    """One register of a parsed frame: ``kind`` WRITE / READ / REPLY (value the physical
    value, None for READ) or WRITE_ERROR / READ_ERROR (value the error code)."""

    kind: int
    register: int
    resolution: int
    value: float | int | None


def _varuint_at(data: bytes, i: int) -> tuple[int, int]:
    value = shift = 0
    for k in range(5):
        if i + k >= len(data):
            raise ValueError("moteus frame: a varuint runs past the end")
        byte = data[i + k]
        value |= (byte & 0x7F) << shift
        shift += 7
        if not byte & 0x80:
            return value, i + k + 1
    raise ValueError("moteus frame: a varuint longer than 5 bytes")


def parse(data: bytes) -> list[Subframe]:
    """Every register subframe of ``data`` in order; 0x50 padding is skipped. A command
    byte this project does not know (streams 0x40.., reserved) ends the frame, as in the
    moteus firmware; a block that runs past the end is a ValueError."""
    data = bytes(data)
    out: list[Subframe] = []
    i, n = 0, len(data)
    while i < n:
        cmd = data[i]
        i += 1
        upper = cmd & 0xF0
        if upper in (WRITE, READ, REPLY):
            res = (cmd >> 2) & 3
            count = cmd & 3
            if not count:
                count, i = _varuint_at(data, i)
            start, i = _varuint_at(data, i)
            if upper == READ:
                out.extend(Subframe(READ, start + k, res, None) for k in range(count))
                continue
            size = _SIZES[res]
            if i + size * count > n:
                raise ValueError(f"moteus frame: block of {count} registers from "
                                 f"0x{start:03x} runs past the end")
            unpack = _STRUCTS[res].unpack_from
            for k in range(count):
                raw = unpack(data, i)[0]
                i += size
                out.append(Subframe(upper, start + k, res, from_raw(raw, start + k, res)))
        elif cmd in (WRITE_ERROR, READ_ERROR):
            reg, i = _varuint_at(data, i)
            code, i = _varuint_at(data, i)
            out.append(Subframe(cmd, reg, INT8, code))
        elif cmd == NOP:
            continue
        else:
            break
    return out


#: the FD length that holds n bytes, n = 0..64 (a table: pad_fd runs on every frame)
_FD_LENGTH_OF = [next(k for k in FD_LENGTHS if k >= n) for n in range(65)]


def fd_length(size: int) -> int:
    """The smallest CAN FD data length holding ``size`` bytes."""
    if not 0 <= size <= 64:
        raise ValueError(f"a CAN FD frame holds at most 64 bytes, got {size!r}")
    return _FD_LENGTH_OF[size]


def pad_fd(data: bytes) -> bytes:
    """``data`` padded with 0x50 (no-op) to a valid CAN FD length."""
    n = len(data)
    if n > 64:
        raise ValueError(f"a CAN FD frame holds at most 64 bytes, got {n}")
    pad = _FD_LENGTH_OF[n] - n
    return data + b"\x50" * pad if pad else data


def fault_name(code: int) -> str:
    """The name of a fault code (``FAULT_<code>`` when unknown)."""
    return FAULT_NAMES.get(code, f"FAULT_{code}")


def mode_name(mode: int) -> str:
    """The name of a mode (``MODE_<n>`` when unknown)."""
    try:
        return Mode(mode).name
    except ValueError:
        return f"MODE_{mode}"


# -- the frames of this project's moteus profile ------------------------------------------
#: What every command queries, in this order: mode (int8), position, velocity, torque
#: (float32: the full resolution of the servo's estimates), fault (int8).
QUERY = read_block(INT8, Register.MODE, 1) + read_block(F32, Register.POSITION, 3) \
    + read_block(INT8, Register.FAULT, 1)
#: The start of the reply to :data:`QUERY` (then mode, 3 floats, ``FAULT_REPLY``, fault).
REPLY_MODE = block_header(REPLY, INT8, Register.MODE, 1)
REPLY_PVT = block_header(REPLY, F32, Register.POSITION, 3)
REPLY_FAULT = block_header(REPLY, INT8, Register.FAULT, 1)
_REPLY = struct.Struct("<2sb2s3f2sb")
REPLY_SIZE = _REPLY.size
STOP = block_header(WRITE, INT8, Register.MODE, 1) + bytes((Mode.STOPPED,))
_POSITION_MODE = block_header(WRITE, INT8, Register.MODE, 1) + bytes((Mode.POSITION,))


class State(NamedTuple):
    """A servo's answer to :data:`QUERY` (physical units, motor side)."""

    mode: int
    position: float      # [rev]
    velocity: float      # [rev/s]
    torque: float        # [N m]
    fault: int


def reply_data(state: State) -> bytes:
    """The reply to :data:`QUERY` (unpadded; :func:`pad_fd` for an FD frame)."""
    return _REPLY.pack(REPLY_MODE, state.mode, REPLY_PVT, state.position, state.velocity,
                       state.torque, REPLY_FAULT, state.fault)


def parse_state(data: bytes) -> State | None:
    """A :class:`State` from a reply; the exact layout of :func:`reply_data` is unpacked
    directly (the per-period path), any other layout through :func:`parse`; None when the
    reply lacks one of the queried registers."""
    if len(data) >= REPLY_SIZE:
        m, mode, p, pos, vel, tq, f, fault = _REPLY.unpack_from(data)
        if m == REPLY_MODE and p == REPLY_PVT and f == REPLY_FAULT:
            return State(mode, pos, vel, tq, fault)
    values = {s.register: s.value for s in parse(data) if s.kind == REPLY}
    try:
        return State(int(values[Register.MODE]), float(values[Register.POSITION]),
                     float(values[Register.VELOCITY]), float(values[Register.TORQUE]),
                     int(values[Register.FAULT]))
    except KeyError:
        return None


class TorqueCommand:
    """Pure torque control: position mode with kp_scale = kd_scale = 0 and a feed-forward
    torque, the servo's own torque limit and watchdog timeout written with it, and
    :data:`QUERY`. Only the torque changes between periods: the rest is built once.

    Layout: mode = 10 (int8); 0x022 feed-forward torque (float32); 0x023, 0x024 kp and
    kd scale = 0 (int8); 0x025 maximum torque (float32); 0x027 watchdog timeout [s]
    (float32); the query: 31 bytes, padded with one 0x50 to the FD length 32.
    """

    def __init__(self, max_torque_nm: float, watchdog_timeout_s: float) -> None:
        self.head = _POSITION_MODE + block_header(
            WRITE, F32, Register.COMMAND_FEEDFORWARD_TORQUE, 1)
        self.tail = (write_block(WRITE, INT8, Register.COMMAND_KP_SCALE, [0.0, 0.0])
                     + write_block(WRITE, F32, Register.COMMAND_POSITION_MAX_TORQUE,
                                   [max_torque_nm])
                     + write_block(WRITE, F32, Register.COMMAND_TIMEOUT, [watchdog_timeout_s])
                     + QUERY)
        self._pack = _STRUCTS[F32].pack
        # the padding is the same every period: added to the tail once
        self.tail = pad_fd(self.head + b"\0\0\0\0" + self.tail)[len(self.head) + 4:]

    def data(self, torque_nm: float) -> bytes:
        """The frame's data for a feed-forward torque [N m, motor side]."""
        return self.head + self._pack(torque_nm) + self.tail


#: :meth:`TorqueCommand.data`'s frame: mode 10, the feed-forward torque, kp and kd scale 0,
#: the maximum torque, the watchdog timeout, :data:`QUERY` and one 0x50 of padding
_COMMAND = struct.Struct("<5sf6sf2sf7s")
_COMMAND_HEAD = _POSITION_MODE + block_header(WRITE, F32, Register.COMMAND_FEEDFORWARD_TORQUE, 1)
_COMMAND_SCALES = write_block(WRITE, INT8, Register.COMMAND_KP_SCALE, [0.0, 0.0]) \
    + block_header(WRITE, F32, Register.COMMAND_POSITION_MAX_TORQUE, 1)
_COMMAND_TIMEOUT = block_header(WRITE, F32, Register.COMMAND_TIMEOUT, 1)
_COMMAND_END = QUERY + b"\x50"
COMMAND_SIZE = _COMMAND.size


def parse_torque_command(data: bytes) -> tuple[float, float, float] | None:
    """``(feed-forward torque [N m], maximum torque [N m], watchdog timeout [s])`` of a
    frame of exactly :class:`TorqueCommand`'s layout, unpacked directly (the per-period
    path of a servo); None for any other layout, which :func:`parse` reads. The values
    are :func:`parse`'s for the same frame (float32 registers, as floats)."""
    if len(data) != COMMAND_SIZE:
        return None
    head, torque, scales, max_torque, timeout_head, timeout, end = _COMMAND.unpack(data)
    if (head == _COMMAND_HEAD and scales == _COMMAND_SCALES
            and timeout_head == _COMMAND_TIMEOUT and end == _COMMAND_END):
        return torque, max_torque, timeout
    return None


def message(arbitration_id: int, data: bytes, *, fd: bool = True,
            timestamp: float = 0.0) -> can.Message:
    """A moteus frame (29-bit id): CAN FD with bit-rate switch, ``data`` padded to an FD
    length; ``fd=False`` a classic frame (at most 8 bytes)."""
    if fd:
        data = pad_fd(data)
    elif len(data) > 8:
        raise ValueError(f"a classic frame holds at most 8 bytes, got {len(data)}")
    return can.Message(timestamp, arbitration_id, True, False, False, None, len(data),
                       bytearray(data), fd, False, fd)
