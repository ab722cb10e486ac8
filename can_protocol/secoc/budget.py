"""Bus load and worst-case response times of the schedule with authentication.

The frames and rates are those of :func:`can_protocol.budget.schedule`, with the frame
lengths of :func:`~can_protocol.budget.classic_frame_bits` and
:func:`~can_protocol.budget.fd_frame_time_s`, changed as the contract's SecOC attributes
say (:func:`~can_protocol.secoc.contract.auth_table`): an ``InFrame`` message grows by
its trailer (on CAN FD to the next FD data length), a ``Separate`` message brings one
cryptographic PDU (``AuthPdu``, 5 bytes) per frame, and every node that sends
``Window`` messages sends one stream authenticator (``AuthWindow``, 4 bytes) every
``SecOCWindowPeriods`` control periods. The freshness syncs are counted as an event
allowance of ``SYNC_ALLOWANCE_HZ`` per node.

Worst-case response times: non-preemptive fixed-priority analysis of CAN (Davis, Burns,
Bril, Lukkien, Real-Time Systems 35, 2007, eqs. 3-8, no queuing jitter): blocking by
the longest lower-priority frame, the level-m busy period, and every instance of the
frame within it; event frames count as sporadic at their allowance rate.

>>> r = authenticated_busload(500.0)
>>> r["worst_case_load"] <= 0.55 and r["safe_state_latency_s"] <= 0.020
True
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

from can_protocol.budget import (
    FD_DLC_SIZES,
    PER_PERIOD,
    Schedule,
    classic_frame_bits,
    fd_frame_time_s,
    schedule,
)
from can_protocol.ids import BusConfig, split_frame_id
from can_protocol.secoc.contract import AUTH_FUNCTIONS, Scheme, auth_table, window_periods

__all__ = [
    "BUDGET_CLASSIC",
    "BUDGET_FD",
    "SYNC_ALLOWANCE_HZ",
    "ScheduledFrame",
    "authenticated_busload",
    "authenticated_frames",
    "response_times",
]

BUDGET_CLASSIC = 0.55
BUDGET_FD = 0.50
SYNC_ALLOWANCE_HZ = 1.0
AUTH_WINDOW_DLC = 4
AUTH_PDU_DLC = 5
SYNC_DLC = 8
_DEFAULT = BusConfig()
#: the DBC's node names at the default node ids (the ids of sphere.dbc)
_NODE_OF = {"Controller": _DEFAULT.controller, "MotorCtrl0": _DEFAULT.motors[0],
            "MotorCtrl1": _DEFAULT.motors[1], "Imu": _DEFAULT.imu, "Bench": _DEFAULT.bench,
            "Localizer": _DEFAULT.localizer}


class ScheduledFrame(NamedTuple):
    """One frame instance of the schedule: identifier (priority), data bytes on the
    wire, rate [Hz] and duration on the bus [s]."""

    name: str
    frame_id: int
    data_bytes: int
    rate_hz: float
    seconds: float


def _duration(data_bytes: int, fd: bool, bitrate: float, data_bitrate: float) -> float:
    if fd:
        return fd_frame_time_s(data_bytes, bitrate, data_bitrate)
    return classic_frame_bits(data_bytes) / bitrate


def _fd_size(n: int) -> int:
    return next(s for s in FD_DLC_SIZES if s >= n)


def authenticated_frames(rate_hz: float, kind: Schedule = "hil", fd: bool = False,
                         bitrate: float = 1e6, data_bitrate: float = 5e6,
                         authenticated: bool = True) -> list[ScheduledFrame]:
    """Every frame instance of the schedule (default node ids), with authentication
    as the contract's attributes say, or without (``authenticated=False``)."""
    rates = {f: r for f, _, r in schedule(rate_hz, kind, BusConfig())}
    table = auth_table(fd=fd)
    periods = window_periods()
    out: list[ScheduledFrame] = []
    window_senders: set[str] = set()

    def add(name: str, fid: int, nbytes: int, rate: float) -> None:
        if rate > 0:
            size = _fd_size(nbytes) if fd else nbytes
            out.append(ScheduledFrame(name, fid, size, rate,
                                      _duration(size, fd, bitrate, data_bitrate)))

    for fid, spec in sorted(table.items()):
        function, _ = split_frame_id(BusConfig(), fid)
        if function not in rates:
            continue  # lock-step frames in the robot schedule
        rate = rates[function]
        scheme = spec.scheme if authenticated else Scheme.NONE
        add(spec.name, fid, spec.dlc + (spec.trailer_bytes if authenticated else 0), rate)
        if scheme is Scheme.SEPARATE:
            add(f"AuthPdu_{spec.sender}", AUTH_FUNCTIONS["AuthPdu"] << 6
                | _NODE_OF[spec.sender], AUTH_PDU_DLC, rate)
        elif scheme is Scheme.WINDOW and function in PER_PERIOD[kind]:
            window_senders.add(spec.sender)
    for sender in sorted(window_senders):
        add(f"AuthWindow_{sender}", AUTH_FUNCTIONS["AuthWindow"] << 6 | _NODE_OF[sender],
            AUTH_WINDOW_DLC, rate_hz / periods)
    if authenticated:
        for sender, node in _NODE_OF.items():
            add(f"FreshnessSync_{sender}", AUTH_FUNCTIONS["FreshnessSync"] << 6 | node,
                SYNC_DLC, SYNC_ALLOWANCE_HZ)
    return out


def response_times(frames: list[ScheduledFrame], bitrate: float = 1e6) -> dict[str, float]:
    """Worst-case response time [s] of every frame (name -> seconds), queued at the
    critical instant with every higher-priority frame; lower id wins arbitration."""
    tau = 1.0 / bitrate
    if sum(f.seconds * f.rate_hz for f in frames) >= 1.0:
        raise ValueError("the schedule overloads the bus: no response-time bound")
    out: dict[str, float] = {}
    for m in frames:
        hp = [k for k in frames if k.frame_id < m.frame_id]
        blocking = max((k.seconds for k in frames if k.frame_id > m.frame_id), default=0.0)
        period = 1.0 / m.rate_hz
        busy = m.seconds
        while True:  # level-m busy period (eq. 6)
            nxt = blocking + sum(math.ceil((busy + tau) / (1.0 / k.rate_hz) - 1e-12)
                                 * k.seconds for k in hp + [m])
            if nxt <= busy + 1e-15:
                break
            busy = nxt
        instances = max(1, math.ceil(busy / period - 1e-12))
        worst = 0.0
        for q in range(instances):  # eqs. 7-8
            w = blocking + q * m.seconds
            while True:
                nxt = blocking + q * m.seconds + sum(
                    math.ceil((w + tau) / (1.0 / k.rate_hz) - 1e-12) * k.seconds for k in hp)
                if nxt <= w + 1e-15:
                    break
                w = nxt
            worst = max(worst, w - q * period + m.seconds)
        out[m.name] = worst
    return out


def authenticated_busload(rate_hz: float = 500.0, kind: Schedule = "hil", fd: bool = False,
                          bitrate: float = 1e6, data_bitrate: float = 5e6,
                          compute_s: float = 0.5e-3) -> dict[str, Any]:
    """Worst-case load of the authenticated schedule as a JSON-ready dict.

    Keys: ``worst_case_load`` and ``unauthenticated_load`` (fractions of the nominal bit
    rate), ``budget``/``fits_budget`` (0.55 classic, 0.50 FD), ``torque_wcrt_s`` (the
    torque commands' worst-case response time), ``authenticator_wcrt_s`` (the slowest
    stream authenticator; classic), ``safe_state_latency_s`` (classic: the longest time
    from a forged ``Window`` frame to zero torque on the bus, ``N T + R_auth + T +
    compute_s + R_torque``, see docs/protocol.md; FD: ``T + compute_s + R_torque``,
    since a forged frame is refused on arrival), and ``frames``.
    """
    period = 1.0 / rate_hz
    frames = authenticated_frames(rate_hz, kind, fd, bitrate, data_bitrate)
    plain = authenticated_frames(rate_hz, kind, fd, bitrate, data_bitrate,
                                 authenticated=False)
    load = sum(f.seconds * f.rate_hz for f in frames)
    base = sum(f.seconds * f.rate_hz for f in plain)
    wcrt = response_times(frames, bitrate)
    torque = max(v for k, v in wcrt.items() if k.startswith("TorqueCmd"))
    auth = [v for k, v in wcrt.items() if k.startswith("AuthWindow")]
    periods = window_periods()
    if fd or not auth:
        latency = period + compute_s + torque
    else:
        latency = periods * period + max(auth) + period + compute_s + torque
    budget = BUDGET_FD if fd else BUDGET_CLASSIC
    return {
        "rate_hz": float(rate_hz),
        "schedule": kind,
        "format": "can_fd_brs" if fd else "classic",
        "bitrate": int(bitrate),
        "data_bitrate": int(data_bitrate) if fd else None,
        "worst_case_load": round(load, 6),
        "unauthenticated_load": round(base, 6),
        "budget": budget,
        "fits_budget": load <= budget,
        "window_periods": None if fd else periods,
        "torque_wcrt_s": round(torque, 7),
        "authenticator_wcrt_s": round(max(auth), 7) if auth and not fd else None,
        "safe_state_latency_s": round(latency, 6),
        "frames": [{"name": f.name, "id": f.frame_id, "bytes": f.data_bytes,
                    "rate_hz": round(f.rate_hz, 3), "load": round(f.seconds * f.rate_hz, 6),
                    "wcrt_s": round(wcrt[f.name], 7)} for f in frames],
    }

