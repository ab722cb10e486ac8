"""``[drives]`` of the moteus family (CAN FD, the register protocol)."""

from __future__ import annotations

from dataclasses import dataclass

from firmware_py.config.drives import DrivesConfig, JointDrive
from firmware_py.config.typed import require

__all__ = ["MoteusJoint", "MoteusDrivesConfig", "CONFIG"]


@dataclass(frozen=True)
class MoteusJoint(JointDrive):
    """A joint's servo: the common keys, its CAN prefix and the watchdog timeout written
    with every command [s]."""

    can_prefix: int = 0
    watchdog_timeout_s: float = 0.1

    def __post_init__(self) -> None:
        super().__post_init__()
        require(0 <= self.can_prefix <= 0x1FFF, "can_prefix",
                f"must be in 0..0x1FFF (13 bits), got {self.can_prefix!r}")
        require(self.watchdog_timeout_s > 0.0, "watchdog_timeout_s",
                f"must be > 0, got {self.watchdog_timeout_s!r}")


@dataclass(frozen=True)
class MoteusDrivesConfig(DrivesConfig):
    """``[drives] kind = "moteus"``.

    joints : the servos (:class:`MoteusJoint`); arm_timeout_s : the replies must show
    position mode within this time of the arm request; encoder_timeout_periods : replies
    older than this many control periods are a missing stream; host_id : the
    controller's own source id on the bus (the destination of the servos' replies).
    """

    kind: str = "moteus"
    joints: tuple[MoteusJoint, ...] = ()
    arm_timeout_s: float = 0.2
    encoder_timeout_periods: int = 3
    host_id: int = 0

    def __post_init__(self) -> None:
        super().__post_init__()
        nodes = [j.node for j in self.joints]
        require(all(n >= 1 for n in nodes), "joints",
                f"moteus servo ids must be in 1..126 (127 is broadcast), got {nodes!r}")
        require(0 <= self.host_id <= 0x7E and self.host_id not in nodes, "host_id",
                f"must be in 0..126 and no servo's id, got {self.host_id!r}")
        require(self.arm_timeout_s > 0.0, "arm_timeout_s",
                f"must be > 0, got {self.arm_timeout_s!r}")
        require(self.encoder_timeout_periods >= 1, "encoder_timeout_periods",
                f"must be >= 1, got {self.encoder_timeout_periods!r}")


CONFIG = MoteusDrivesConfig
