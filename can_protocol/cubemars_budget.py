"""Worst-case bus load with CubeMars AK drives in MIT mode instead of the contract's drives.

The same rule and frame lengths as :mod:`can_protocol.budget` (classic 11-bit frames,
worst-case stuffing). Per control period: one command (DLC 8) to each drive and its
reply (DLC 8), the IMU's gyro and accelerometer (DLC 8 each) and, in the ``hil``
schedule, Step and StepDone; the IMU's magnetometer (50 Hz), the controller's status and
timing (10 Hz); event allowances of 10 Hz per instance for the contract's E-stops and
arm command and for the enter / exit motor-mode frames (DLC 8, per drive) and their
replies. The drives send nothing of their own accord.
"""

from __future__ import annotations

import argparse
from typing import Any, Literal

from can_protocol.budget import EVENT_ALLOWANCE_HZ, FIXED_RATE_HZ, classic_schedule_load
from can_protocol.codecs import CODECS
from can_protocol.ids import Function

__all__ = ["cubemars_busload", "SCHEDULE"]

_DLC = 8


def cubemars_busload(rate_hz: float = 500.0, kind: Literal["hil", "robot"] = "hil",
                     bitrate: int = 1_000_000, *, drives: int = 2) -> dict[str, Any]:
    """Worst-case load of the schedule above as a JSON-ready dict (keys as
    :func:`can_protocol.odrive_budget.odrive_busload`)."""
    if not rate_hz > 0:
        raise ValueError(f"rate must be > 0 Hz, got {rate_hz!r}")
    rows: list[tuple[str, int, int, float, bool]] = [   # name, count, dlc, rate, per period
        ("MIT command", drives, _DLC, rate_hz, True),
        ("MIT reply", drives, _DLC, rate_hz, True),
        ("ImuGyro", 1, CODECS[Function.IMU_GYRO].dlc, rate_hz, True),
        ("ImuAccel", 1, CODECS[Function.IMU_ACCEL].dlc, rate_hz, True),
    ]
    if kind == "hil":
        rows += [("Step", 1, CODECS[Function.STEP].dlc, rate_hz, True),
                 ("StepDone", 1, CODECS[Function.STEP_DONE].dlc, rate_hz, True)]
    for f in (Function.IMU_MAG, Function.CONTROLLER_STATUS, Function.CONTROLLER_TIMING):
        rows.append((f.name, 1, CODECS[f].dlc, FIXED_RATE_HZ[f], False))
    rows += [("ESTOP", 2, CODECS[Function.ESTOP].dlc, EVENT_ALLOWANCE_HZ[Function.ESTOP], False),
             ("ARM_CMD", 1, CODECS[Function.ARM_CMD].dlc,
              EVENT_ALLOWANCE_HZ[Function.ARM_CMD], False),
             ("motor mode", drives, _DLC, 10.0, False),
             ("motor mode reply", drives, _DLC, 10.0, False)]
    return {
        "drives": "cubemars",
        "rate_hz": float(rate_hz),
        "schedule": kind,
        **classic_schedule_load(rows, rate_hz, bitrate),
    }


class CubeMarsSchedule:
    """``can-protocol busload --drives cubemars``
    (:class:`can_protocol.families.BusLoadSchedule`)."""

    def add_arguments(self, group: argparse._ArgumentGroup) -> None:
        return None

    def busload(self, args: argparse.Namespace) -> dict[str, Any]:
        if args.fd:
            raise ValueError("MIT-mode drives are classic CAN (no --fd)")
        return cubemars_busload(args.rate, args.schedule, args.bitrate)


SCHEDULE = CubeMarsSchedule()
