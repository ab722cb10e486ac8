"""Worst-case bus load with moteus servos (CAN FD, 29-bit ids, bit-rate switch).

**A CAN FD frame with bit-rate switch** (ISO 11898-1:2015), ``n`` data bytes (a valid FD
length), at nominal bit rate ``f_n`` and data bit rate ``f_d``:

* arbitration phase, at ``f_n``: SOF, the id, and the control bits up to BRS:
  ``A = 17`` bits with an 11-bit id (SOF 1, id 11, RRS, IDE, FDF, res, BRS) or
  ``A = 37`` with a 29-bit id (SOF 1, base id 11, SRR, IDE, id extension 18, RRS, FDF,
  res, BRS);
* data phase, at ``f_d``: ESI, DLC 4 and the data, ``D = 5 + 8 n`` bits;
* dynamic stuffing runs from SOF to the last data bit, ``L = A + D`` bits: at most one
  stuff bit after the first 5 equal bits and after every 4 more, ``S = floor((L - 1) /
  4)`` in all, of which at most ``S_A = floor((A - 1) / 4)`` fall in the arbitration
  phase; the worst-case duration puts ``S_A`` there (nominal bits are the longer ones)
  and ``S - S_A`` in the data phase;
* the CRC field, at ``f_d``: the stuff count (4 bits: 3-bit Gray count and parity), the
  CRC (17 bits for ``n <= 16``, 21 bits above), the fixed stuff bits (one before the
  stuff count and one after every 4 bits of stuff count and CRC: 6 with CRC-17, 7 with
  CRC-21) and the CRC delimiter (the switch back to ``f_n`` is at its sample point;
  counted in the data phase);
* then at ``f_n``: ACK slot, ACK delimiter, EOF 7 and the 3-bit interframe space, 12 bits.

``t = (A + S_A + 12) / f_n + (D + S - S_A + 4 + CRC + fixed + 1) / f_d``.

Schedule per control period: one command with query (32 bytes, :class:`TorqueCommand`)
to each servo and its reply (20 bytes), the IMU's gyro and accelerometer (classic, 8
bytes each) and, in the ``hil`` schedule, Step and StepDone; the IMU's magnetometer
(50 Hz) and the controller's status and timing (10 Hz); event allowances of 10 Hz per
instance for the contract's E-stops and arm command and for a stop (3 bytes) to each
servo. The contract's frames are classic 11-bit frames at ``f_n``, or with
``contract_fd`` the contract's CAN FD variant (11-bit, bit-rate switch; ``[bus] fd``).
For 11-bit frames the formula gives the same durations as
:func:`can_protocol.budget.fd_frame_time_s`.
"""

from __future__ import annotations

import argparse
from typing import Any, Literal

from can_protocol.budget import BUDGET, EVENT_ALLOWANCE_HZ, FIXED_RATE_HZ, classic_frame_bits
from can_protocol.codecs import CODECS
from can_protocol.ids import Function
from can_protocol.moteus import QUERY, REPLY_SIZE, STOP, TorqueCommand, fd_length

__all__ = ["fd_frame_bits", "fd_frame_time_s", "moteus_busload", "SCHEDULE"]


def fd_frame_bits(data_bytes: int, extended: bool = True) -> tuple[int, int]:
    """(bits at the nominal rate, bits at the data rate) of a worst-case stuffed CAN FD
    frame with bit-rate switch carrying ``data_bytes`` (rounded up to an FD length)."""
    n = fd_length(data_bytes)
    a = 37 if extended else 17
    d = 5 + 8 * n
    s = (a + d - 1) // 4
    s_a = (a - 1) // 4
    crc = 17 if n <= 16 else 21
    fixed = 6 if crc == 17 else 7
    return a + s_a + 12, d + (s - s_a) + 4 + crc + fixed + 1


def fd_frame_time_s(data_bytes: int, nominal_bitrate: float, data_bitrate: float,
                    extended: bool = True) -> float:
    """Worst-case duration [s] of the frame of :func:`fd_frame_bits`."""
    nom, dat = fd_frame_bits(data_bytes, extended)
    return nom / nominal_bitrate + dat / data_bitrate


def moteus_busload(rate_hz: float = 500.0, kind: Literal["hil", "robot"] = "hil",
                   bitrate: int = 1_000_000, data_bitrate: int = 5_000_000, *,
                   drives: int = 2, contract_fd: bool = False) -> dict[str, Any]:
    """Worst-case load of the schedule above as a JSON-ready dict (keys as
    :func:`can_protocol.budget.busload`); ``worst_case_load`` is the fraction of the time
    the bus is busy."""
    if not rate_hz > 0:
        raise ValueError(f"rate must be > 0 Hz, got {rate_hz!r}")
    if data_bitrate < bitrate:
        raise ValueError("the data bit rate must be at least the nominal bit rate")
    command = len(TorqueCommand(1.0, 0.1).data(0.0))
    # name, count, bytes, rate, per period, FD (29-bit) or classic (11-bit)
    rows: list[tuple[str, int, int, float, bool, bool]] = [
        ("moteus command + query", drives, command, rate_hz, True, True),
        ("moteus reply", drives, fd_length(REPLY_SIZE), rate_hz, True, True),
        ("ImuGyro", 1, CODECS[Function.IMU_GYRO].dlc, rate_hz, True, False),
        ("ImuAccel", 1, CODECS[Function.IMU_ACCEL].dlc, rate_hz, True, False),
    ]
    if kind == "hil":
        rows += [("Step", 1, CODECS[Function.STEP].dlc, rate_hz, True, False),
                 ("StepDone", 1, CODECS[Function.STEP_DONE].dlc, rate_hz, True, False)]
    for f in (Function.IMU_MAG, Function.CONTROLLER_STATUS, Function.CONTROLLER_TIMING):
        rows.append((f.name, 1, CODECS[f].dlc, FIXED_RATE_HZ[f], False, False))
    rows += [("ESTOP", 2, CODECS[Function.ESTOP].dlc, EVENT_ALLOWANCE_HZ[Function.ESTOP],
              False, False),
             ("ARM_CMD", 1, CODECS[Function.ARM_CMD].dlc,
              EVENT_ALLOWANCE_HZ[Function.ARM_CMD], False, False),
             ("moteus stop", drives, fd_length(len(STOP)), 10.0, False, True)]
    busy = per_hz = 0.0
    frames = []
    for name, count, size, rate, per_period, fd in rows:
        if fd:
            seconds = fd_frame_time_s(size, bitrate, data_bitrate)
        elif contract_fd:
            seconds = fd_frame_time_s(size, bitrate, data_bitrate, extended=False)
        else:
            seconds = classic_frame_bits(size) / bitrate
        load = count * rate * seconds
        busy += load
        if per_period:
            per_hz += count * seconds
        frames.append({"name": name, "instances": count, "bytes": size, "fd": fd,
                       "rate_hz": rate, "frame_us": round(seconds * 1e6, 3),
                       "load": round(load, 6)})
    fixed = busy - per_hz * rate_hz
    return {
        "drives": "moteus",
        "rate_hz": float(rate_hz),
        "schedule": kind,
        "format": "can_fd_brs",
        "contract_format": "can_fd_brs" if contract_fd else "classic",
        "bitrate": int(bitrate),
        "data_bitrate": int(data_bitrate),
        "query_bytes": len(QUERY),
        "worst_case_load": round(busy, 6),
        "budget": BUDGET,
        "fits_budget": busy <= BUDGET,
        "max_rate_hz_within_budget": round((BUDGET - fixed) / per_hz, 1),
        "frames": frames,
    }


class MoteusSchedule:
    """``can-protocol busload --drives moteus`` (:class:`can_protocol.families.BusLoadSchedule`):
    the servos' frames on CAN FD at ``--data-bitrate`` (default 5e6), the contract's as
    CAN FD with ``--fd``."""

    def add_arguments(self, group: argparse._ArgumentGroup) -> None:
        return None

    def busload(self, args: argparse.Namespace) -> dict[str, Any]:
        return moteus_busload(args.rate, args.schedule, args.bitrate,
                              int(args.data_bitrate or 5_000_000), contract_fd=args.fd)


SCHEDULE = MoteusSchedule()
