"""Worst-case bus load of the contract for a control rate and a schedule.

Classic CAN, 11-bit id, ``s`` data bytes: the worst-case frame length with bit stuffing
is ``47 + 8 s + floor((34 + 8 s - 1) / 4)`` bits (Davis, Burns, Bril, Lukkien, "CAN
schedulability analysis: refuted, revisited and revised", Real-Time Systems 35, 2007,
eq. 1: 34 stuffable header/CRC bits, 13 fixed bits incl. the 3-bit interframe space).

CAN FD (ISO 11898-1:2015, 11-bit id, bit-rate switch): arbitration phase SOF..BRS 17 bits
plus at most 4 stuff bits and the end ACK..IFS 12 bits at the nominal rate; the data
phase ESI + DLC + data with worst-case dynamic stuffing, the 4-bit stuff count, the
17/21-bit CRC with its fixed stuff bits (one per 4 bits) and the CRC delimiter at the
data rate. This is an upper estimate of the standard's exact count.

Schedule (which frames at which rate): the per-period frames (2 torque commands, 2
encoders, gyro, accel; plus Step and StepDone in the ``"hil"`` schedule) at the control
rate, the fixed-rate frames at the DBC's cycle time, event frames (E-stop, arm, setpoint) at an
allowance of ``EVENT_ALLOWANCE_HZ`` per instance.

>>> round(busload(500.0)["worst_case_load"], 3)
0.496
"""

from __future__ import annotations

import argparse
from typing import Any, Literal

from can_protocol.ids import BusConfig, Function, id_table

__all__ = [
    "SCHEDULE",
    "STANDARD_BITRATES",
    "ContractSchedule",
    "lowest_standard_bitrate",
    "EVENT_ALLOWANCE_HZ",
    "FD_DLC_SIZES",
    "FIXED_RATE_HZ",
    "PER_PERIOD",
    "ScheduleRow",
    "busload",
    "classic_frame_bits",
    "classic_schedule_load",
    "fd_frame_time_s",
    "schedule",
]

Schedule = Literal["hil", "robot"]

PER_PERIOD: dict[str, frozenset[Function]] = {
    "robot": frozenset({Function.TORQUE_CMD, Function.ENCODER, Function.IMU_GYRO,
                        Function.IMU_ACCEL}),
}
PER_PERIOD["hil"] = PER_PERIOD["robot"] | {Function.STEP, Function.STEP_DONE}
FIXED_RATE_HZ: dict[Function, float] = {
    Function.IMU_MAG: 50.0,
    Function.MOTOR_STATUS: 50.0,
    Function.CONTROLLER_STATUS: 10.0,
    Function.CONTROLLER_TIMING: 10.0,
    Function.POSITION_FIX: 50.0,
}
# the operator sends velocity setpoints or target points (same DLC): one 20 Hz allowance
EVENT_ALLOWANCE_HZ: dict[Function, float] = {Function.ESTOP: 10.0, Function.ARM_CMD: 10.0,
                                             Function.SETPOINT: 20.0,
                                             Function.TARGET_POINT: 0.0}
FD_DLC_SIZES = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)
BUDGET = 0.5


def classic_frame_bits(data_bytes: int, stuffing: bool = True) -> int:
    """Bits of a classic 11-bit data frame with ``data_bytes`` bytes, worst-case stuffed."""
    if not 0 <= data_bytes <= 8:
        raise ValueError(f"classic CAN carries 0..8 data bytes, got {data_bytes}")
    stuff = (34 + 8 * data_bytes - 1) // 4 if stuffing else 0
    return 47 + 8 * data_bytes + stuff


def fd_frame_time_s(data_bytes: int, nominal_bitrate: float, data_bitrate: float) -> float:
    """Worst-case duration [s] of an 11-bit CAN FD frame with bit-rate switch."""
    size = next((n for n in FD_DLC_SIZES if n >= data_bytes), None)
    if size is None:
        raise ValueError(f"CAN FD carries at most 64 data bytes, got {data_bytes}")
    nominal_bits = 17 + 4 + 12
    crc = 17 if size <= 16 else 21
    data_bits = 1 + 4 + 8 * size
    data_bits += (data_bits - 1) // 4            # dynamic stuffing, worst case
    data_bits += 4 + crc + -(-(4 + crc) // 4)    # stuff count, CRC, fixed stuff bits
    data_bits += 1                               # CRC delimiter
    return nominal_bits / nominal_bitrate + data_bits / data_bitrate


def schedule(rate_hz: float, kind: Schedule = "hil",
             config: BusConfig | None = None) -> list[tuple[Function, int, float]]:
    """The schedule as (function, instances on the bus, rate per instance [Hz])."""
    if not rate_hz > 0:
        raise ValueError(f"rate must be > 0 Hz, got {rate_hz!r}")
    if kind not in PER_PERIOD:
        raise ValueError(f"schedule must be one of {sorted(PER_PERIOD)}, got {kind!r}")
    config = BusConfig() if config is None else config
    instances: dict[Function, int] = {}
    for function, _, _ in id_table(config):
        instances[function] = instances.get(function, 0) + 1
    out = []
    for function in Function:
        if function in PER_PERIOD[kind]:
            rate = float(rate_hz)
        elif function in FIXED_RATE_HZ:
            rate = FIXED_RATE_HZ[function]
        elif function in EVENT_ALLOWANCE_HZ:
            rate = EVENT_ALLOWANCE_HZ[function]
        else:
            continue  # lock-step frames in the robot schedule
        out.append((function, instances[function], rate))
    return out


def busload(rate_hz: float = 500.0, kind: Schedule = "hil", config: BusConfig | None = None,
            fd: bool | None = None, data_bitrate: float | None = None) -> dict[str, Any]:
    """Worst-case bus load of the schedule as a JSON-ready dict.

    Returns keys ``worst_case_load`` (fraction of the nominal bit rate, stuffed),
    ``nominal_load`` (classic only, no stuffing), ``worst_case_bits_per_s``,
    ``budget``/``fits_budget`` (0.5), ``max_rate_hz_within_budget`` (the load is affine
    in the control rate), ``bitrate_needed_for_budget`` (classic), and ``frames``.
    ``fd`` and ``data_bitrate`` default to the config's.
    """
    config = BusConfig() if config is None else config
    bitrate = float(config.bitrate)
    fd = config.fd if fd is None else fd
    if fd:
        data_bitrate = float(config.data_bitrate if data_bitrate is None else data_bitrate)
        if data_bitrate < bitrate:
            raise ValueError("the data bit rate must be at least the nominal bit rate")
    from can_protocol.codecs import CODECS  # generated from the DBC: only when needed

    dlc = {f: codec.dlc for f, codec in CODECS.items()}
    frames = []
    busy = nominal = per_hz = 0.0
    for function, count, rate in schedule(rate_hz, kind, config):
        if fd:
            seconds = fd_frame_time_s(dlc[function], bitrate, data_bitrate)
            bits = seconds * bitrate  # nominal-bit equivalents
        else:
            bits = float(classic_frame_bits(dlc[function]))
            nominal += count * rate * classic_frame_bits(dlc[function], stuffing=False)
        load = count * rate * bits / bitrate
        busy += load
        if function in PER_PERIOD[kind]:
            per_hz += count * bits / bitrate
        frames.append({"name": function.name, "function": int(function), "instances": count,
                       "dlc": dlc[function], "rate_hz": rate, "bits_worst": round(bits, 2),
                       "load": round(load, 6)})
    fixed = busy - per_hz * rate_hz
    return {
        "rate_hz": float(rate_hz),
        "schedule": kind,
        "format": "can_fd_brs" if fd else "classic",
        "bitrate": int(bitrate),
        "data_bitrate": int(data_bitrate) if fd else None,
        "worst_case_load": round(busy, 6),
        "nominal_load": None if fd else round(nominal / bitrate, 6),
        "worst_case_bits_per_s": round(busy * bitrate, 1),
        "budget": BUDGET,
        "fits_budget": busy <= BUDGET,
        "max_rate_hz_within_budget": round((BUDGET - fixed) / per_hz, 1),
        "bitrate_needed_for_budget": None if fd else round(busy * bitrate / BUDGET),
        "frames": frames,
    }


#: The classic CAN bit rates of a robot's bus [bit/s].
STANDARD_BITRATES = (125_000, 250_000, 500_000, 1_000_000)


def lowest_standard_bitrate(bits_per_s: float, budget: float = BUDGET) -> int | None:
    """The lowest classic CAN bit rate at which ``bits_per_s`` stays within ``budget``."""
    return next((b for b in STANDARD_BITRATES if bits_per_s <= budget * b), None)


#: One row of a drive family's classic-CAN schedule: name, instances, DLC, rate [Hz], and
#: whether it is sent every control period (its rate follows the control rate).
ScheduleRow = tuple[str, int, int, float, bool]


def classic_schedule_load(rows: list[ScheduleRow], rate_hz: float,
                          bitrate: int) -> dict[str, Any]:
    """The worst-case load of ``rows`` on classic CAN at ``bitrate`` (stuffed frame bits),
    as the JSON keys every family's ``busload`` shares, from ``"format"`` on: the load, the
    budget, the highest control rate within it (the per-period rows scale with it, the
    others stay) and the bit rate it needs."""
    busy = per_hz = 0.0
    frames = []
    for name, count, dlc, rate, per_period in rows:
        bits = classic_frame_bits(dlc)
        load = count * rate * bits / bitrate
        busy += load
        if per_period:
            per_hz += count * bits / bitrate
        frames.append({"name": name, "instances": count, "dlc": dlc, "rate_hz": rate,
                       "bits_worst": bits, "load": round(load, 6)})
    fixed = busy - per_hz * rate_hz
    return {
        "format": "classic",
        "bitrate": int(bitrate),
        "worst_case_load": round(busy, 6),
        "worst_case_bits_per_s": round(busy * bitrate, 1),
        "budget": BUDGET,
        "fits_budget": busy <= BUDGET,
        "max_rate_hz_within_budget": round((BUDGET - fixed) / per_hz, 1),
        "bitrate_needed_for_budget": round(busy * bitrate / BUDGET),
        "lowest_standard_bitrate": lowest_standard_bitrate(busy * bitrate),
        "frames": frames,
    }


class ContractSchedule:
    """``can-protocol busload --drives sphere``: the contract's own frames
    (:class:`can_protocol.families.BusLoadSchedule`)."""

    def add_arguments(self, group: argparse._ArgumentGroup) -> None:
        return None

    def busload(self, args: argparse.Namespace) -> dict[str, Any]:
        config = BusConfig(bitrate=args.bitrate)
        result = busload(args.rate, args.schedule, config, fd=args.fd,
                         data_bitrate=args.data_bitrate)
        if not args.fd:
            result["lowest_standard_bitrate"] = lowest_standard_bitrate(
                result["worst_case_bits_per_s"])
        return result


SCHEDULE = ContractSchedule()
