"""Worst-case bus load with ODrive drives (CANSimple) instead of the contract's drives.

The same rule and frame lengths as :mod:`can_protocol.budget` (classic 11-bit frames,
worst-case stuffing). Per control period: Set_Input_Torque to each drive (DLC 4), the
IMU's gyro and accelerometer (DLC 8 each) and, in the ``hil`` schedule, Step and
StepDone; per encoder period (the control period by default: 2 ms at 500 Hz) each
drive's Get_Encoder_Estimates (DLC 8); per heartbeat period (20 ms) each drive's
Heartbeat (DLC 8); the IMU's magnetometer (50 Hz), the controller's status and timing
(10 Hz); event allowances of 10 Hz per instance for the contract's E-stops and arm
command and for the ODrive commands of the arm sequence (Set_Controller_Mode DLC 8,
Clear_Errors DLC 1, Set_Axis_State DLC 4, Estop DLC 0, per drive).
"""

from __future__ import annotations

import argparse
from typing import Any, Literal

from can_protocol.argtypes import number
from can_protocol.budget import (
    EVENT_ALLOWANCE_HZ,
    FIXED_RATE_HZ,
    STANDARD_BITRATES,
    classic_schedule_load,
    lowest_standard_bitrate,
)
from can_protocol.codecs import CODECS
from can_protocol.ids import Function
from can_protocol.odrive import CODECS as OD_CODECS
from can_protocol.odrive import Cmd

__all__ = ["odrive_busload", "STANDARD_BITRATES", "lowest_standard_bitrate", "SCHEDULE"]


def odrive_busload(rate_hz: float = 500.0, kind: Literal["hil", "robot"] = "hil",
                   bitrate: int = 1_000_000, *, firmware: str = "0.6",
                   encoder_hz: float | None = None, heartbeat_hz: float = 200.0,
                   drives: int = 2) -> dict[str, Any]:
    """Worst-case load of the schedule above as a JSON-ready dict (keys as
    :func:`can_protocol.budget.busload`, plus ``lowest_standard_bitrate``)."""
    if not rate_hz > 0:
        raise ValueError(f"rate must be > 0 Hz, got {rate_hz!r}")
    enc_hz = float(rate_hz if encoder_hz is None else encoder_hz)
    od = OD_CODECS[firmware]
    rows: list[tuple[str, int, int, float, bool]] = [   # name, count, dlc, rate, per period
        ("Set_Input_Torque", drives, od[Cmd.SET_INPUT_TORQUE].dlc, rate_hz, True),
        ("Get_Encoder_Estimates", drives, od[Cmd.GET_ENCODER_ESTIMATES].dlc, enc_hz,
         encoder_hz is None),
        ("Heartbeat", drives, od[Cmd.HEARTBEAT].dlc, heartbeat_hz, False),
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
              EVENT_ALLOWANCE_HZ[Function.ARM_CMD], False)]
    for cmd in (Cmd.SET_CONTROLLER_MODE, Cmd.CLEAR_ERRORS, Cmd.SET_AXIS_STATE, Cmd.ESTOP):
        rows.append((od[cmd].name, drives, od[cmd].dlc, 10.0, False))
    return {
        "drives": "odrive",
        "firmware": firmware,
        "rate_hz": float(rate_hz),
        "schedule": kind,
        **classic_schedule_load(rows, rate_hz, bitrate),
    }


class ODriveSchedule:
    """``can-protocol busload --drives odrive`` (:class:`can_protocol.families.BusLoadSchedule`)."""

    def add_arguments(self, group: argparse._ArgumentGroup) -> None:
        group.add_argument("--firmware", choices=("0.6", "0.5"), default="0.6",
                           help="ODrive firmware line (with --drives odrive)")
        group.add_argument("--encoder-hz", type=number(minimum=0), default=None,
                           help="ODrive encoder-estimate rate (default: the control rate)")
        group.add_argument("--heartbeat-hz", type=number(minimum=0), default=200.0,
                           help="ODrive heartbeat rate (default 200: the shipped 5 ms "
                                "heartbeat)")

    def busload(self, args: argparse.Namespace) -> dict[str, Any]:
        if args.fd:
            raise ValueError("CANSimple drives are classic CAN (no --fd)")
        return odrive_busload(args.rate, args.schedule, args.bitrate, firmware=args.firmware,
                              encoder_hz=args.encoder_hz, heartbeat_hz=args.heartbeat_hz)


SCHEDULE = ODriveSchedule()
