"""``[odrive_emulator]``: what the emulated ODrive axes are and do (bench only).

The drives' node ids, gearboxes, directions and encoder zero offsets are the robot's
``[drives]`` table (the hardware as it is wired); this table holds what the drive itself
is configured to do and the faults to inject. Names follow the ODrive's own settings
(``axis.config.can.encoder_msg_rate_ms`` ...).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

from firmware_py.config.typed import require
from hil_bench.emulator.drive_faults import DriveFault

__all__ = ["ODriveFault", "ODriveEmulatorConfig", "ODRIVE_FAULT_KINDS", "parse_odrive_fault"]


@dataclass(frozen=True)
class ODriveFault(DriveFault):
    """One injected drive fault on the axis with node id ``node``, from plant time
    ``start_s`` for ``duration_s`` (None: to the end; the error faults latch anyway).

    drv_fault / undervoltage / motor_over_temp : the axis sets the error bit and disarms;
    watchdog_starve : the host's Set_Input_* frames to the node are lost (a full transmit
    queue), so the watchdog expires; heartbeat_stop : the node sends no heartbeat;
    duplicate_node : a second device with the same node id sends heartbeats too.
    """

    KINDS: ClassVar[tuple[str, ...]] = ("drv_fault", "undervoltage", "motor_over_temp",
                                       "watchdog_starve", "heartbeat_stop", "duplicate_node")


ODRIVE_FAULT_KINDS: tuple[str, ...] = ODriveFault.KINDS


@dataclass(frozen=True)
class ODriveEmulatorConfig:
    """The emulated drives (both axes alike).

    firmware : the line it runs ("0.6" or "0.5"); fw_version : (major, minor, revision)
    answered to Get_Version (0.6 only); heartbeat_msg_rate_ms, encoder_msg_rate_ms :
    cyclic message periods (0 = off); enable_watchdog, watchdog_timeout_s : the axis
    watchdog; torque_limit_nm : the drive's own motor-side torque limit (its current limit
    times the torque constant); current_lag_s : current-loop time constant; cpr : encoder
    counts per motor turn; vel_noise_turns_s : velocity-estimate noise (1 sigma);
    torque_constant_nm_per_a : for Get_Iq; bus_voltage_v : DC bus; calibrated : motor
    and encoder calibrated at power-up (pre-calibrated drive); calibration_s : duration of
    a calibration sequence; faults : injections.
    """

    firmware: Literal["0.6", "0.5"] = "0.6"
    fw_version: tuple[int, int, int] = (0, 6, 10)
    hw_version: tuple[int, int, int] = (4, 4, 58)
    heartbeat_msg_rate_ms: int = 20
    encoder_msg_rate_ms: int = 2
    enable_watchdog: bool = True
    watchdog_timeout_s: float = 0.05
    torque_limit_nm: float = 0.5
    current_lag_s: float = 0.0005
    cpr: int = 16384
    vel_noise_turns_s: float = 0.002
    torque_constant_nm_per_a: float = 0.0827
    bus_voltage_v: float = 24.0
    calibrated: bool = True
    calibration_s: float = 2.0
    faults: tuple[ODriveFault, ...] = ()
    seed: int = 7

    def __post_init__(self) -> None:
        require(self.heartbeat_msg_rate_ms >= 0, "heartbeat_msg_rate_ms", "must be >= 0")
        require(self.encoder_msg_rate_ms >= 0, "encoder_msg_rate_ms", "must be >= 0")
        require(self.watchdog_timeout_s > 0.0, "watchdog_timeout_s", "must be > 0")
        require(self.torque_limit_nm > 0.0, "torque_limit_nm", "must be > 0")
        require(self.current_lag_s >= 0.0, "current_lag_s", "must be >= 0")
        require(self.cpr >= 1, "cpr", f"must be >= 1, got {self.cpr!r}")
        require(self.vel_noise_turns_s >= 0.0, "vel_noise_turns_s", "must be >= 0")
        require(self.calibration_s > 0.0, "calibration_s", "must be > 0")


def parse_odrive_fault(spec: str) -> ODriveFault:
    """``KIND:NODE[:START[:DURATION]]`` from the command line."""
    return ODriveFault.parse(spec, "--odrive-fault")
