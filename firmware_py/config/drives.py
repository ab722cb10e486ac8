"""The ``[drives]`` table: which motor-drive family the controller speaks, per joint.

``kind`` names the family (:mod:`can_protocol.families`; ``"sphere"``, the project's own
contract, by default). The table's other keys are the family's own: each family has its
schema, a subclass of :class:`DrivesConfig` (``firmware_py/drives/<family>/config.py``),
and :func:`build_drives` builds the table with the schema of the family it names, so a
key of another family is an unknown key at load.

Every family has the joints (``[[drives.joints]]``, joint 1 first): the drive's node id,
the gear ratio (motor turns per joint turn), the direction (+1: a positive motor turn is
a positive joint angle, -1 the other way), the encoder zero offset (the motor-side
position at joint angle 0 [rev]) and the motor-side torque limit [N m]; a family may
extend :class:`JointDrive` with keys of its own. For the sphere family the node ids are
``[bus] motors`` and the joints are not used.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from can_protocol import families
from firmware_py.config.typed import ConfigError, build, require

__all__ = ["JointDrive", "DrivesConfig", "build_drives", "schema_of"]


@dataclass(frozen=True)
class JointDrive:
    """One joint's drive: node id, gearbox, direction, zero offset, motor-side limit."""

    node: int
    gear_ratio: float = 1.0
    direction: int = 1
    zero_offset_turns: float = 0.0
    torque_limit_nm: float = 1.0

    def __post_init__(self) -> None:
        require(0 <= self.node <= 0x7E, "node", f"must be in 0..126, got {self.node!r}")
        require(self.gear_ratio > 0.0, "gear_ratio", f"must be > 0, got {self.gear_ratio!r}")
        require(self.direction in (1, -1), "direction", f"must be 1 or -1, got "
                f"{self.direction!r}")
        require(self.torque_limit_nm > 0.0, "torque_limit_nm",
                f"must be > 0, got {self.torque_limit_nm!r}")


@dataclass(frozen=True)
class DrivesConfig:
    """``[drives]`` of the sphere family, and the base of every family's schema.

    kind : drive family (a name in :func:`can_protocol.families.names`);
    joints : per joint (two for the ball robot; empty for ``sphere``).
    """

    kind: str = "sphere"
    joints: tuple[JointDrive, ...] = ()

    def __post_init__(self) -> None:
        nodes = [j.node for j in self.joints]
        require(len(set(nodes)) == len(nodes), "joints",
                f"node ids must differ, got {nodes!r}")


def schema_of(kind: str) -> type[DrivesConfig]:
    """The ``[drives]`` schema of family ``kind``; a ConfigError naming ``drives.kind``
    for a family that is not known or cannot be imported."""
    try:
        return families.entry(kind).load("config")
    except families.UnknownFamily as exc:
        raise ConfigError(f"drives.kind: {exc}") from None


def build_drives(data: Any, where: str = "drives", system: str | None = None
                 ) -> DrivesConfig:
    """``[drives]`` built with the schema of the family its ``kind`` names."""
    kind = data.get("kind", "sphere") if isinstance(data, dict) else "sphere"
    if not isinstance(kind, str):
        raise ConfigError(f"{where}.kind: expected a string, got {kind!r}")
    return build(schema_of(kind), data, where)
