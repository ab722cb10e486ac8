"""``[cubemars_emulator]``: what the emulated CubeMars AK drives are and do (bench only).

The motor ids, master id, actuator model, gear ratios, directions and zero offsets are
the robot's ``[drives]`` table (the hardware as wired); this table holds the drives' own
settings (as set with CubeMars' configuration tool) and the faults to inject.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from firmware_py.config.typed import require
from hil_bench.emulator.drive_faults import DriveFault

__all__ = ["CubeMarsFault", "CubeMarsEmulatorConfig", "CUBEMARS_FAULT_KINDS", "ERROR_CODES"]

#: the reply's error code (byte 7) of each error injection (can_protocol.cubemars.ERROR_NAMES)
ERROR_CODES = {"over_temperature": 1, "over_current": 2, "over_voltage": 3,
               "under_voltage": 4, "encoder_fault": 5, "phase_current_unbalance": 6}


@dataclass(frozen=True)
class CubeMarsFault(DriveFault):
    """One injected fault on the drive of motor id ``node`` from plant time ``start_s``
    for ``duration_s`` (None: to the end).

    over_temperature ... phase_current_unbalance : the drive reports that error code in
    every reply while the fault lasts, leaves motor mode at its start (no torque) and
    does not enter it again until the fault is over; reply_stop : the drive takes the
    frames but does not answer; command_loss : the frames to the drive are lost (no
    reply either; with ``can_timeout_s`` the drive leaves motor mode on its own).
    """

    KINDS: ClassVar[tuple[str, ...]] = (*ERROR_CODES, "reply_stop", "command_loss")


CUBEMARS_FAULT_KINDS: tuple[str, ...] = CubeMarsFault.KINDS


@dataclass(frozen=True)
class CubeMarsEmulatorConfig:
    """The emulated drives (both alike).

    torque_limit_nm : the drive's own limit at the output shaft (its current limit times
    the torque constant and gear; 0: the model's range); current_lag_s : current-loop
    time constant; can_timeout_s : the configuration tool's CAN timeout, after which the
    drive leaves motor mode when no frame came (0: none, as older firmware);
    zero_silence_s : how long the drive is silent after a set-zero frame;
    vel_noise_rad_s : noise of the reported velocity (1 sigma, output shaft);
    temperature_c : reported temperature (90 during an over-temperature fault).
    """

    torque_limit_nm: float = 0.0
    current_lag_s: float = 0.0005
    can_timeout_s: float = 0.0
    zero_silence_s: float = 1.0
    vel_noise_rad_s: float = 0.0
    temperature_c: int = 35
    faults: tuple[CubeMarsFault, ...] = ()
    seed: int = 7

    def __post_init__(self) -> None:
        require(self.torque_limit_nm >= 0.0, "torque_limit_nm", "must be >= 0")
        require(self.current_lag_s >= 0.0, "current_lag_s", "must be >= 0")
        require(self.can_timeout_s >= 0.0, "can_timeout_s", "must be >= 0")
        require(self.zero_silence_s >= 0.0, "zero_silence_s", "must be >= 0")
        require(self.vel_noise_rad_s >= 0.0, "vel_noise_rad_s", "must be >= 0")
        require(0 <= self.temperature_c <= 255, "temperature_c", "must be in 0..255")
