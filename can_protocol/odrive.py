"""ODrive CANSimple: ids, enums, error bits and the codecs of the two firmware lines.

The project's ODrive DBCs (``odrive_cansimple.dbc`` for firmware 0.6.x, ODrive S1 / Pro;
``odrive_cansimple_05.dbc`` for 0.5.x, ODrive v3.x) are the source of the layouts; the
codecs are generated from them (:mod:`can_protocol.odrive_codegen`). Frame id:
``node_id << 5 | cmd_id``, node 0..0x3E (0x3F broadcast). The enums and error bits are
those of the ODrive sources (docs/drives.md lists the sources and the choices made where
they are silent). This module imports nothing of the rest of the project.
"""

from __future__ import annotations

import copy
import enum
from pathlib import Path
from typing import Literal

import can
import cantools

from can_protocol.odrive_codegen import ODriveCodec, build_codecs

__all__ = [
    "AxisState", "ControlMode", "InputMode", "ProcedureResult", "Cmd", "FIRMWARE_LINES",
    "DBC_PATHS", "CODECS", "AXIS_ERRORS", "WATCHDOG_BIT", "ESTOP_BIT", "BROADCAST",
    "odrive_frame_id", "split_id", "error_names", "message", "request", "node_ids",
    "render_odrive_dbc",
]

Firmware = Literal["0.6", "0.5"]
FIRMWARE_LINES: tuple[str, ...] = ("0.6", "0.5")
_HERE = Path(__file__).parent
DBC_PATHS: dict[str, Path] = {"0.6": _HERE / "odrive_cansimple.dbc",
                              "0.5": _HERE / "odrive_cansimple_05.dbc"}
BROADCAST = 0x3F


class Cmd(enum.IntEnum):
    """CANSimple command ids used by this project (the same on 0.5 and 0.6 unless noted)."""

    GET_VERSION = 0x00          # 0.6 only
    HEARTBEAT = 0x01
    ESTOP = 0x02
    GET_ERROR = 0x03            # 0.6; 0.5: Get_Motor_Error
    SET_AXIS_STATE = 0x07
    GET_ENCODER_ESTIMATES = 0x09
    SET_CONTROLLER_MODE = 0x0B
    SET_INPUT_POS = 0x0C
    SET_INPUT_VEL = 0x0D
    SET_INPUT_TORQUE = 0x0E
    SET_LIMITS = 0x0F
    GET_IQ = 0x14
    GET_TEMPERATURE = 0x15      # 0.6 only
    REBOOT = 0x16               # 0.6 only
    GET_BUS_VOLTAGE_CURRENT = 0x17
    CLEAR_ERRORS = 0x18
    GET_TORQUES = 0x1C          # 0.6 only


class AxisState(enum.IntEnum):
    UNDEFINED = 0
    IDLE = 1
    STARTUP_SEQUENCE = 2
    FULL_CALIBRATION_SEQUENCE = 3
    MOTOR_CALIBRATION = 4
    ENCODER_INDEX_SEARCH = 6
    ENCODER_OFFSET_CALIBRATION = 7
    CLOSED_LOOP_CONTROL = 8
    LOCKIN_SPIN = 9
    ENCODER_DIR_FIND = 10
    HOMING = 11
    ENCODER_HALL_POLARITY_CALIBRATION = 12
    ENCODER_HALL_PHASE_CALIBRATION = 13
    ANTICOGGING_CALIBRATION = 14


class ControlMode(enum.IntEnum):
    VOLTAGE_CONTROL = 0
    TORQUE_CONTROL = 1
    VELOCITY_CONTROL = 2
    POSITION_CONTROL = 3


class InputMode(enum.IntEnum):
    INACTIVE = 0
    PASSTHROUGH = 1
    VEL_RAMP = 2
    POS_FILTER = 3
    TRAP_TRAJ = 5
    TORQUE_RAMP = 6


class ProcedureResult(enum.IntEnum):
    SUCCESS = 0
    BUSY = 1
    CANCELLED = 2
    DISARMED = 3
    NO_RESPONSE = 4
    POLE_PAIR_CPR_MISMATCH = 5
    PHASE_RESISTANCE_OUT_OF_RANGE = 6
    PHASE_INDUCTANCE_OUT_OF_RANGE = 7
    UNBALANCED_PHASES = 8
    INVALID_MOTOR_TYPE = 9
    ILLEGAL_HALL_STATE = 10
    TIMEOUT = 11
    HOMING_WITHOUT_ENDSTOP = 12
    INVALID_STATE = 13
    NOT_CALIBRATED = 14
    NOT_CONVERGING = 15


#: Heartbeat Axis_Error bits per firmware line (0.6: ODriveError; 0.5: AxisError).
AXIS_ERRORS: dict[str, dict[int, str]] = {
    "0.6": {0x1: "INITIALIZING", 0x2: "SYSTEM_LEVEL", 0x4: "TIMING_ERROR",
            0x8: "MISSING_ESTIMATE", 0x10: "BAD_CONFIG", 0x20: "DRV_FAULT",
            0x40: "MISSING_INPUT", 0x100: "DC_BUS_OVER_VOLTAGE",
            0x200: "DC_BUS_UNDER_VOLTAGE", 0x400: "DC_BUS_OVER_CURRENT",
            0x800: "DC_BUS_OVER_REGEN_CURRENT", 0x1000: "CURRENT_LIMIT_VIOLATION",
            0x2000: "MOTOR_OVER_TEMP", 0x4000: "INVERTER_OVER_TEMP",
            0x8000: "VELOCITY_LIMIT_VIOLATION", 0x10000: "POSITION_LIMIT_VIOLATION",
            0x01000000: "WATCHDOG_TIMER_EXPIRED", 0x02000000: "ESTOP_REQUESTED",
            0x04000000: "SPINOUT_DETECTED", 0x08000000: "BRAKE_RESISTOR_DISARMED",
            0x10000000: "THERMISTOR_DISCONNECTED", 0x40000000: "CALIBRATION_ERROR"},
    "0.5": {0x1: "INVALID_STATE", 0x40: "MOTOR_FAILED", 0x80: "SENSORLESS_ESTIMATOR_FAILED",
            0x100: "ENCODER_FAILED", 0x200: "CONTROLLER_FAILED",
            0x800: "WATCHDOG_TIMER_EXPIRED", 0x1000: "MIN_ENDSTOP_PRESSED",
            0x2000: "MAX_ENDSTOP_PRESSED", 0x4000: "ESTOP_REQUESTED",
            0x20000: "HOMING_WITHOUT_ENDSTOP", 0x40000: "OVER_TEMP",
            0x80000: "UNKNOWN_POSITION"},
}
#: The CANSimple messages a host sends to an axis as commands (data frames it does not
#: answer), the one of every control period first: what a recording of a run holds of
#: the host's side, besides its ``Get_*`` requests.
HOST_COMMANDS: tuple[Cmd, ...] = (Cmd.SET_INPUT_TORQUE, Cmd.SET_AXIS_STATE,
                                  Cmd.SET_CONTROLLER_MODE, Cmd.CLEAR_ERRORS, Cmd.ESTOP,
                                  Cmd.SET_INPUT_POS, Cmd.SET_INPUT_VEL, Cmd.SET_LIMITS,
                                  Cmd.REBOOT)
#: The error bit an expired watchdog and an Estop set, per firmware line.
WATCHDOG_BIT = {"0.6": 0x01000000, "0.5": 0x800}
ESTOP_BIT = {"0.6": 0x02000000, "0.5": 0x4000}

#: The generated codecs, per firmware line, by command id.
CODECS: dict[str, dict[int, ODriveCodec]] = {fw: build_codecs(p) for fw, p in DBC_PATHS.items()}


def odrive_frame_id(node: int, cmd: int) -> int:
    """``node << 5 | cmd`` (11-bit standard id)."""
    if not 0 <= node <= BROADCAST:
        raise ValueError(f"ODrive node id must be in 0..63, got {node!r}")
    if not 0 <= cmd <= 0x1F:
        raise ValueError(f"CANSimple command id must be in 0..31, got {cmd!r}")
    return node << 5 | cmd


def split_id(arbitration_id: int) -> tuple[int, int]:
    """(node, cmd) of a CANSimple frame id."""
    return arbitration_id >> 5, arbitration_id & 0x1F


def node_ids(node: int) -> range:
    """Every frame id of ``node`` (its 32 commands)."""
    return range(node << 5, (node << 5) + 32)


def error_names(bits: int, firmware: str = "0.6") -> list[str]:
    """Names of the set error bits (lowest first); an unknown bit is ``BIT_0x...``."""
    table = AXIS_ERRORS[firmware]
    out = []
    b = 1
    while b <= bits:
        if bits & b:
            out.append(table.get(b, f"BIT_0x{b:X}"))
        b <<= 1
    return out


def message(node: int, cmd: int, data: bytes = b"", *, timestamp: float = 0.0) -> can.Message:
    """A classic data frame of ``cmd`` to/from ``node``."""
    return can.Message(timestamp, node << 5 | cmd, False, False, False, None, len(data),
                       bytearray(data))


def request(node: int, cmd: int, *, rtr: bool = True, timestamp: float = 0.0) -> can.Message:
    """A request for a ``Get_*`` value: an RTR frame (DLC = the answer's length, as the
    official tools send it) or, for CAN FD buses and 0.5.5+, a data frame of DLC 0."""
    if rtr:
        return can.Message(timestamp=timestamp, arbitration_id=node << 5 | cmd,
                           is_extended_id=False, is_remote_frame=True, dlc=8)
    return message(node, cmd, b"", timestamp=timestamp)


def render_odrive_dbc(nodes: list[int] | tuple[int, ...], firmware: str = "0.6") -> str:
    """The project's ODrive DBC of ``firmware`` for the drives ``nodes`` (messages
    ``Axis<node>_<name>`` at ``node << 5 | cmd``), e.g. for ``cantools decode`` of a trace."""
    if len(set(nodes)) != len(nodes):
        raise ValueError(f"ODrive node ids must differ, got {list(nodes)}")
    db = cantools.database.load_file(str(DBC_PATHS[firmware]))
    out = cantools.database.can.Database(version=db.version)
    for node in nodes:
        odrive_frame_id(node, 0)            # range check
        for msg in db.messages:
            c = copy.deepcopy(msg)
            c.frame_id = node << 5 | msg.frame_id
            c.name = msg.name.replace("Axis0_", f"Axis{node}_")
            out.messages.append(c)
    out.refresh()
    return out.as_dbc_string()
