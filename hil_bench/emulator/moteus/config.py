"""``[moteus_emulator]``: what the emulated moteus servos are and do (bench only).

The servo ids, CAN prefixes, gearboxes, directions and zero offsets are the robot's
``[drives]`` table (the hardware as wired); this table holds the servos' own settings
(names after moteus' ``servo.*`` configuration) and the faults to inject.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

from firmware_py.config.typed import require
from hil_bench.emulator.drive_faults import DriveFault

__all__ = ["MoteusFault", "MoteusEmulatorConfig", "MOTEUS_FAULT_KINDS", "FAULT_CODES",
           "parse_moteus_fault"]


@dataclass(frozen=True)
class MoteusFault(DriveFault):
    """One injected fault on servo ``node`` from plant time ``start_s`` for
    ``duration_s`` (None: to the end; the fault codes latch anyway).

    motor_driver_fault / under_voltage / over_temperature / encoder_fault : mode 1 with
    that code (left only by a stop); watchdog_starve : the host's frames to the servo are
    lost, so its watchdog expires (mode 11); reply_stop : the servo does not answer.
    """

    KINDS: ClassVar[tuple[str, ...]] = ("motor_driver_fault", "under_voltage",
                                       "over_temperature", "encoder_fault", "watchdog_starve",
                                       "reply_stop")


MOTEUS_FAULT_KINDS: tuple[str, ...] = MoteusFault.KINDS

#: the fault code (register 0x00f) each latched injection sets (moteus ``fw/error.h``)
FAULT_CODES = {"motor_driver_fault": 33, "under_voltage": 40, "over_temperature": 38,
               "encoder_fault": 35}


@dataclass(frozen=True)
class MoteusEmulatorConfig:
    """The emulated servos (both alike).

    default_timeout_s : ``servo.default_timeout_s``, the watchdog when a command does not
    write register 0x027; timeout_mode : ``servo.timeout_mode``, what mode 11 does (0:
    no torque, 12: zero velocity, a damping ``timeout_kd_nm_s_per_rev`` motor side);
    torque_limit_nm : ``servo.max_current_A`` times the torque constant (motor side);
    current_lag_s : current-loop time constant; prepare_s : time in modes 2-4 from stopped
    to position mode; encoder_counts : counts per motor turn of the position reported;
    vel_noise_rev_s : velocity noise (1 sigma); voltage_v, temperature_c : reported.
    """

    default_timeout_s: float = 0.1
    timeout_mode: Literal[0, 12] = 12
    timeout_kd_nm_s_per_rev: float = 0.05
    torque_limit_nm: float = 0.5
    current_lag_s: float = 0.0005
    prepare_s: float = 0.0
    encoder_counts: int = 16384
    vel_noise_rev_s: float = 0.002
    voltage_v: float = 24.0
    temperature_c: float = 35.0
    faults: tuple[MoteusFault, ...] = ()
    seed: int = 7

    def __post_init__(self) -> None:
        require(self.default_timeout_s > 0.0, "default_timeout_s", "must be > 0")
        require(self.timeout_kd_nm_s_per_rev >= 0.0, "timeout_kd_nm_s_per_rev", "must be >= 0")
        require(self.torque_limit_nm > 0.0, "torque_limit_nm", "must be > 0")
        require(self.current_lag_s >= 0.0, "current_lag_s", "must be >= 0")
        require(self.prepare_s >= 0.0, "prepare_s", "must be >= 0")
        require(self.encoder_counts >= 1, "encoder_counts", "must be >= 1")
        require(self.vel_noise_rev_s >= 0.0, "vel_noise_rev_s", "must be >= 0")


def parse_moteus_fault(spec: str) -> MoteusFault:
    """``KIND:NODE[:START[:DURATION]]`` from the command line."""
    return MoteusFault.parse(spec, "--moteus-fault")
