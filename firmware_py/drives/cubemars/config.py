"""``[drives]`` of the CubeMars family (AK actuators in MIT mode, classic CAN)."""

from __future__ import annotations

from dataclasses import dataclass

from can_protocol.cubemars import MODELS
from firmware_py.config.drives import DrivesConfig
from firmware_py.config.typed import require

__all__ = ["CubeMarsDrivesConfig", "CONFIG"]


@dataclass(frozen=True)
class CubeMarsDrivesConfig(DrivesConfig):
    """``[drives] kind = "cubemars"``.

    joints : the drives (node = the drive's CAN id, 1..127; gear_ratio : a reduction
    after the actuator, 1 when the joint is on its output shaft; zero_offset_turns : the
    output shaft's position [rev] at joint angle 0; torque_limit_nm : at the output
    shaft); actuator : the AK model (its MIT-mode ranges, ``can_protocol.cubemars.MODELS``);
    host_id : the drives' master id, the id of their replies; arm_timeout_s : each drive
    must answer the enter-motor-mode frame within this; encoder_timeout_periods : no reply
    for this many control periods is a missing reply.
    """

    kind: str = "cubemars"
    actuator: str = "AK80-9"
    host_id: int = 0
    arm_timeout_s: float = 0.2
    encoder_timeout_periods: int = 3

    def __post_init__(self) -> None:
        super().__post_init__()
        nodes = [j.node for j in self.joints]
        require(self.actuator in MODELS, "actuator",
                f"{self.actuator!r} is not one of {sorted(MODELS)}")
        require(all(1 <= n <= 0x7F for n in nodes), "joints",
                f"CubeMars motor ids must be in 1..127, got {nodes!r}")
        require(0 <= self.host_id <= 0x7FF and self.host_id not in nodes, "host_id",
                f"the master id must be an 11-bit id and no motor's id, got "
                f"{self.host_id!r}")
        require(self.arm_timeout_s > 0.0, "arm_timeout_s",
                f"must be > 0, got {self.arm_timeout_s!r}")
        require(self.encoder_timeout_periods >= 1, "encoder_timeout_periods",
                f"must be >= 1, got {self.encoder_timeout_periods!r}")


CONFIG = CubeMarsDrivesConfig
