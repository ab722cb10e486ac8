"""Function codes, node ids and arbitration identifiers of the bus contract.

An 11-bit identifier is built from a 5-bit function code and a 6-bit node id, the same
field widths as ODrive's CANSimple. In the default ``"function_major"`` layout the
function code takes the upper bits (``id = function << 6 | node``) so that arbitration
follows the function's priority on every node; ``"node_major"`` is CANSimple's order
(``id = node << 5 | function``). README.md explains the choice.

>>> cfg = BusConfig()
>>> hex(frame_id(cfg, Function.TORQUE_CMD, cfg.motors[0]))
'0x42'
>>> split_frame_id(cfg, 0x042)
(<Function.TORQUE_CMD: 1>, 2)
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Literal

__all__ = [
    "BusConfig",
    "Function",
    "NODE_ID_MAX",
    "data_id",
    "frame_id",
    "id_table",
    "priority_violations",
    "split_frame_id",
]

NODE_ID_MAX = 63
_FUNCTION_BITS = 5
_NODE_BITS = 6


class Function(enum.IntEnum):
    """Function codes; a lower code wins arbitration (E-stop highest)."""

    ESTOP = 0
    TORQUE_CMD = 1
    ARM_CMD = 2
    ENCODER = 3
    IMU_GYRO = 4
    IMU_ACCEL = 5
    IMU_MAG = 6
    STEP = 7
    STEP_DONE = 8
    MOTOR_STATUS = 9
    CONTROLLER_STATUS = 10
    CONTROLLER_TIMING = 11
    POSITION_FIX = 12
    SETPOINT = 13
    TARGET_POINT = 14


# The priority classes of the requirement, highest first; within a class order is free.
PRIORITY_CLASSES: tuple[tuple[str, frozenset[Function]], ...] = (
    ("estop", frozenset({Function.ESTOP})),
    ("torque", frozenset({Function.TORQUE_CMD})),
    ("command", frozenset({Function.ARM_CMD})),
    ("sensor", frozenset({Function.ENCODER, Function.IMU_GYRO, Function.IMU_ACCEL,
                          Function.IMU_MAG})),
    ("lockstep", frozenset({Function.STEP, Function.STEP_DONE})),
    ("status", frozenset({Function.MOTOR_STATUS, Function.CONTROLLER_STATUS,
                          Function.CONTROLLER_TIMING})),
    # a fix carries its own age and is fused as a delayed measurement: arbitration delay
    # costs it nothing, so it yields to every frame but the operator's setpoint (the last code)
    ("localization", frozenset({Function.POSITION_FIX})),
    ("setpoint", frozenset({Function.SETPOINT, Function.TARGET_POINT})),
)


@dataclass(frozen=True)
class BusConfig:
    """Node ids and identifier layout of one bus (the ``[bus]`` table).

    controller, imu, bench, localizer : node ids (0..63); motors : node ids of the joint-1 and
    joint-2 motor controllers; layout : ``"function_major"`` (``function << 6 | node``,
    priority by function) or ``"node_major"`` (ODrive CANSimple order ``node << 5 |
    function``); counter_max_delta : largest accepted alive-counter step (1..14);
    bitrate : nominal bit rate [bit/s]; fd : the CAN FD variant of the contract (same
    ids, payloads and E2E, sent as FD frames with bit-rate switch); data_bitrate : its
    data-phase bit rate [bit/s]. Node ids must be distinct, and distinct in their low 4
    bits, which enter the E2E data ID.
    """

    controller: int = 1
    motors: tuple[int, int] = (2, 3)
    imu: int = 4
    bench: int = 5
    localizer: int = 6
    layout: Literal["function_major", "node_major"] = "function_major"
    counter_max_delta: int = 2
    bitrate: int = 1_000_000
    fd: bool = False
    data_bitrate: int = 5_000_000

    def __post_init__(self) -> None:
        named = {"controller": self.controller, "motors[0]": self.motors[0],
                 "motors[1]": self.motors[1], "imu": self.imu, "bench": self.bench,
                 "localizer": self.localizer}
        for key, node in named.items():
            if not 0 <= node <= NODE_ID_MAX:
                raise ValueError(f"{key}: node id must be in 0..{NODE_ID_MAX}, got {node!r}")
        low: dict[int, str] = {}
        for key, node in named.items():
            if node & 0x0F in low:
                raise ValueError(f"{key}: node id {node} collides with {low[node & 0x0F]} "
                                 "(node ids must differ in their low 4 bits)")
            low[node & 0x0F] = key
        if self.layout not in ("function_major", "node_major"):
            raise ValueError(f"layout: must be 'function_major' or 'node_major', "
                             f"got {self.layout!r}")
        if not 1 <= self.counter_max_delta <= 14:
            raise ValueError(f"counter_max_delta: must be in 1..14, got "
                             f"{self.counter_max_delta!r}")
        if not 10_000 <= self.bitrate <= 1_000_000:
            raise ValueError(f"bitrate: must be in 10000..1000000 bit/s, got {self.bitrate!r}")
        if not self.bitrate <= self.data_bitrate <= 8_000_000:
            raise ValueError(f"data_bitrate: must be in bitrate..8000000 bit/s, got "
                             f"{self.data_bitrate!r}")


def frame_id(config: BusConfig, function: Function, node: int) -> int:
    """The 11-bit arbitration id of ``function`` for node ``node`` under ``config``."""
    if config.layout == "function_major":
        return int(function) << _NODE_BITS | node
    return node << _FUNCTION_BITS | int(function)


def split_frame_id(config: BusConfig, arbitration_id: int) -> tuple[Function, int] | None:
    """Inverse of :func:`frame_id`; None when the id names no known function."""
    if not 0 <= arbitration_id <= 0x7FF:
        return None
    if config.layout == "function_major":
        code, node = arbitration_id >> _NODE_BITS, arbitration_id & NODE_ID_MAX
    else:
        code, node = arbitration_id & 0x1F, arbitration_id >> _FUNCTION_BITS
    try:
        return Function(code), node
    except ValueError:
        return None


def data_id(function: Function, node: int) -> int:
    """E2E data ID of one message instance: ``function << 4 | (node & 0x0F)`` (8 bits)."""
    return (int(function) << 4 | node & 0x0F) & 0xFF


def id_table(config: BusConfig) -> list[tuple[Function, int, int]]:
    """Every (function, node, arbitration id) the contract uses under ``config``.

    Per function the node in the id is the sender, except for the commands
    (TORQUE_CMD, ARM_CMD, SETPOINT, TARGET_POINT), where it is the receiving node.
    """
    m0, m1 = config.motors
    nodes: dict[Function, tuple[int, ...]] = {
        Function.ESTOP: (config.controller, config.bench),
        Function.TORQUE_CMD: (m0, m1),
        Function.ARM_CMD: (config.controller, m0, m1),
        Function.ENCODER: (m0, m1),
        Function.IMU_GYRO: (config.imu,),
        Function.IMU_ACCEL: (config.imu,),
        Function.IMU_MAG: (config.imu,),
        Function.STEP: (config.bench,),
        Function.STEP_DONE: (config.controller,),
        Function.MOTOR_STATUS: (m0, m1),
        Function.CONTROLLER_STATUS: (config.controller,),
        Function.CONTROLLER_TIMING: (config.controller,),
        Function.POSITION_FIX: (config.localizer,),
        Function.SETPOINT: (config.controller,),
        Function.TARGET_POINT: (config.controller,),
    }
    return [(f, n, frame_id(config, f, n)) for f in Function for n in nodes[f]]


def priority_violations(config: BusConfig) -> list[str]:
    """Pairs of frames whose arbitration order contradicts the priority classes.

    Empty for the ``function_major`` layout; the ODrive order (``node_major``) lets a
    low node id's status frame beat a higher node id's E-stop.
    """
    rank = {f: i for i, (_, fs) in enumerate(PRIORITY_CLASSES) for f in fs}
    table = id_table(config)
    found = []
    for fa, na, ida in table:
        for fb, nb, idb in table:
            if rank[fa] < rank[fb] and ida > idb:
                found.append(f"{fa.name}@{na} (0x{ida:03X}) loses to {fb.name}@{nb} (0x{idb:03X})")
    return found
