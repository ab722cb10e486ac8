"""IMU periods out of a recorded bus trace (for the radius calibration).

Reads any trace python-can's :func:`can.LogReader` reads (candump ``-L`` ``.log``,
``.asc``, ``.blf``, ``.csv``, ``.trc``), validates every frame with the project's
:class:`can_protocol.Receiver` (E2E, counters, ranges) and pairs each accelerometer
frame with the latest gyro frame before it into one
:class:`~firmware_py.estimation.calibration.ImuSample` at the accelerometer's timestamp
(the IMU sends the two frames of a period back to back).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import can_protocol as cp
from can_protocol.tracefile import TraceFileError, iter_log_messages
from firmware_py.estimation.calibration import ImuSample

__all__ = ["ImuTrace", "read_imu_trace"]


@dataclass
class ImuTrace:
    """IMU samples of a trace, with what was left out and why."""

    samples: list[ImuSample]
    frames: int = 0
    rejected: Counter = field(default_factory=Counter)
    unpaired_accel: int = 0


def read_imu_trace(path: str | Path, bus: cp.BusConfig, start_s: float | None = None,
                   end_s: float | None = None, max_pair_gap_s: float = 0.005) -> ImuTrace:
    """IMU samples of the trace at ``path`` between ``start_s`` and ``end_s`` seconds
    after its first frame (module docstring).

    Frames the receiver rejects are counted by reason and skipped; an accelerometer frame
    whose gyro partner is missing or older than ``max_pair_gap_s`` is skipped and counted.
    A file that is missing or cannot be read as a trace raises
    :class:`can_protocol.tracefile.TraceFileError` naming it.
    """
    path = Path(path)
    if not path.exists():
        raise TraceFileError(f"trace not found: {path}")
    rx = cp.Receiver(bus)
    out = ImuTrace(samples=[])
    t0: float | None = None
    gyro: tuple[float, np.ndarray] | None = None
    for msg in iter_log_messages(path):
        if msg.is_error_frame or msg.is_remote_frame:
            continue
        if t0 is None:
            t0 = msg.timestamp
        t = msg.timestamp - t0
        if start_s is not None and t < start_s:
            continue
        if end_s is not None and t > end_s:
            break
        out.frames += 1
        try:
            value = rx.decode(msg)
        except cp.FrameRejected as exc:
            if exc.function in (cp.Function.IMU_GYRO, cp.Function.IMU_ACCEL):
                out.rejected[exc.reason.value] += 1
            continue
        if isinstance(value, cp.ImuGyro) and value.node == bus.imu:
            gyro = (t, np.array([value.wx, value.wy, value.wz]))
        elif isinstance(value, cp.ImuAccel) and value.node == bus.imu:
            if gyro is None or not 0.0 <= t - gyro[0] <= max_pair_gap_s:
                out.unpaired_accel += 1
                continue
            out.samples.append(ImuSample(t, gyro[1], np.array([value.ax, value.ay, value.az])))
            gyro = None
    return out
