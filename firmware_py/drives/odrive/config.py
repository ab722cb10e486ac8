"""``[drives]`` of the ODrive family (CANSimple, firmware 0.6 or 0.5)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from firmware_py.config.drives import DrivesConfig
from firmware_py.config.typed import require

__all__ = ["ODriveDrivesConfig", "CONFIG"]


@dataclass(frozen=True)
class ODriveDrivesConfig(DrivesConfig):
    """``[drives] kind = "odrive"``.

    firmware : ODrive firmware line, ``"0.6"`` (S1 / Pro) or ``"0.5"`` (v3.x);
    version_timeout_s : the Get_Version answer must come within this time of start;
    arm_timeout_s : the heartbeat must show CLOSED_LOOP_CONTROL within this time of the
    arm request; heartbeat_period_s : the drives' configured heartbeat period [s];
    heartbeat_timeout_s : a heartbeat older than this is a missing heartbeat (0 = 5
    heartbeat periods); encoder_timeout_periods : encoder estimates older than this many
    control periods are a missing stream.
    """

    kind: str = "odrive"
    firmware: Literal["0.6", "0.5"] = "0.6"
    version_timeout_s: float = 0.5
    arm_timeout_s: float = 0.2
    heartbeat_period_s: float = 0.02
    heartbeat_timeout_s: float = 0.0
    encoder_timeout_periods: int = 3

    def __post_init__(self) -> None:
        super().__post_init__()
        nodes = [j.node for j in self.joints]
        require(all(n <= 0x3E for n in nodes), "joints",
                f"ODrive node ids must be in 0..62 (63 is broadcast), got {nodes!r}")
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


CONFIG = ODriveDrivesConfig
