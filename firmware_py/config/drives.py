"""The ``[drives]`` table: which motor-drive family the controller speaks, per joint.

``kind = "sphere"`` (default) is the project's own contract (``sphere.dbc``: torque
commands, encoders and heartbeats with E2E protection); ``kind = "odrive"`` speaks ODrive
CANSimple to two ODrive axes (docs/drives.md). Families are plugins
(:mod:`firmware_py.drives`); this table is the same for all of them, a family reads the
keys it needs.

Per joint (``[[drives.joints]]``, joint 1 first): the drive's node id, the gear ratio
(motor turns per joint turn), the direction (+1: a positive motor turn is a positive
joint angle, -1 the other way), the encoder zero offset (the motor-side position at joint
angle 0 [rev]) and the motor-side torque limit [N m]; for moteus also the servo's CAN
prefix and the watchdog timeout written with every command. For the sphere family the
node ids are ``[bus] motors`` and the other keys are not used. The ranges of the node
ids are the family's (ODrive 0..62, moteus 1..126), checked on load.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from firmware_py.config.typed import require

__all__ = ["JointDrive", "DrivesConfig"]


@dataclass(frozen=True)
class JointDrive:
    """One joint's drive: node id, gearbox, direction, zero offset, motor-side limit."""

    node: int
    gear_ratio: float = 1.0
    direction: int = 1
    zero_offset_turns: float = 0.0
    torque_limit_nm: float = 1.0
    can_prefix: int = 0
    watchdog_timeout_s: float = 0.1

    def __post_init__(self) -> None:
        require(0 <= self.node <= 0x7E, "node", f"must be in 0..126, got {self.node!r}")
        require(0 <= self.can_prefix <= 0x1FFF, "can_prefix",
                f"must be in 0..0x1FFF (13 bits), got {self.can_prefix!r}")
        require(self.watchdog_timeout_s > 0.0, "watchdog_timeout_s",
                f"must be > 0, got {self.watchdog_timeout_s!r}")
        require(self.gear_ratio > 0.0, "gear_ratio", f"must be > 0, got {self.gear_ratio!r}")
        require(self.direction in (1, -1), "direction", f"must be 1 or -1, got "
                f"{self.direction!r}")
        require(self.torque_limit_nm > 0.0, "torque_limit_nm",
                f"must be > 0, got {self.torque_limit_nm!r}")


@dataclass(frozen=True)
class DrivesConfig:
    """``[drives]``.

    kind : drive family (a name in :data:`firmware_py.drives.FAMILIES`);
    joints : per joint (two for the ball robot; empty for ``sphere``);
    firmware : ODrive firmware line, ``"0.6"`` (S1 / Pro) or ``"0.5"`` (v3.x);
    version_timeout_s : the Get_Version answer must come within this time of start;
    arm_timeout_s : the heartbeat must show CLOSED_LOOP_CONTROL within this time of the
    arm request; heartbeat_timeout_s : a heartbeat older than this is a missing
    heartbeat (0 = the family's default: 5 heartbeat periods, from heartbeat_period_s);
    heartbeat_period_s : the drives' configured heartbeat period [s];
    encoder_timeout_periods : encoder estimates (moteus: replies) older than this many
    control periods are a missing stream; host_id : moteus, the controller's own
    source id on the bus (the destination of the servos' replies); CubeMars, the drives'
    master id (the id of their replies); actuator : CubeMars only, the AK model (its
    MIT-mode ranges, ``can_protocol.cubemars.MODELS``).
    """

    kind: str = "sphere"
    joints: tuple[JointDrive, ...] = ()
    firmware: Literal["0.6", "0.5"] = "0.6"
    version_timeout_s: float = 0.5
    arm_timeout_s: float = 0.2
    heartbeat_period_s: float = 0.02
    heartbeat_timeout_s: float = 0.0
    encoder_timeout_periods: int = 3
    host_id: int = 0
    actuator: str = "AK80-9"

    def __post_init__(self) -> None:
        nodes = [j.node for j in self.joints]
        require(len(set(nodes)) == len(nodes), "joints",
                f"node ids must differ, got {nodes!r}")
        if self.kind == "odrive":
            require(all(n <= 0x3E for n in nodes), "joints",
                    f"ODrive node ids must be in 0..62 (63 is broadcast), got {nodes!r}")
        elif self.kind == "moteus":
            require(all(n >= 1 for n in nodes), "joints",
                    f"moteus servo ids must be in 1..126 (127 is broadcast), got {nodes!r}")
            require(0 <= self.host_id <= 0x7E and self.host_id not in nodes, "host_id",
                    f"must be in 0..126 and no servo's id, got {self.host_id!r}")
        for name in ("version_timeout_s", "arm_timeout_s", "heartbeat_period_s"):
            value = getattr(self, name)
            require(value > 0.0, name, f"must be > 0, got {value!r}")
        require(self.heartbeat_timeout_s >= 0.0, "heartbeat_timeout_s",
                f"must be >= 0, got {self.heartbeat_timeout_s!r}")
        require(self.encoder_timeout_periods >= 1, "encoder_timeout_periods",
                f"must be >= 1, got {self.encoder_timeout_periods!r}")

    @property
    def heartbeat_limit_s(self) -> float:
        """The missing-heartbeat limit [s]."""
        return self.heartbeat_timeout_s or 5.0 * self.heartbeat_period_s
