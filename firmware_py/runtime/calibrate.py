"""``firmware-py calibrate-radius``: the rolling-radius scale from a recorded roll.

Glue between a trace on disk, the controller's configuration and the pure calibration
(:mod:`firmware_py.estimation.calibration`, docs/estimation.md "Radius calibration").
"""

from __future__ import annotations

from pathlib import Path

import can_protocol as cp
from firmware_py.config.controller import ControllerConfig
from firmware_py.config.runtime import RuntimeConfig
from firmware_py.estimation.calibration import (
    CalibrationError,
    RadiusCalibration,
    calibrate_rolling_radius,
    dead_reckon_roll,
)
from firmware_py.runtime.build import shell_estimator
from firmware_py.runtime.imu_trace import ImuTrace, read_imu_trace

__all__ = ["calibrate_from_trace"]


def calibrate_from_trace(config: ControllerConfig, trace: str | Path, distance_m: float,
                         distance_std_m: float = 0.002, start_s: float | None = None,
                         end_s: float | None = None
                         ) -> tuple[RadiusCalibration, ImuTrace]:
    """Dead-reckon the roll recorded in ``trace`` with the controller's estimator and
    compare it with the tape-measured ``distance_m`` between its start and end marks.

    The roll must start at rest (the estimator levels on the first accelerometer
    reading); ``start_s`` / ``end_s`` cut the trace (seconds after its first frame).
    """
    imu = read_imu_trace(trace, getattr(config, "bus", None) or cp.BusConfig(), start_s,
                         end_s)
    if len(imu.samples) < 2:
        raise CalibrationError(f"{trace}: {len(imu.samples)} IMU samples in the window "
                               f"({imu.frames} frames read, rejected {dict(imu.rejected)})")
    estimator = shell_estimator(config, (config.runtime or RuntimeConfig()).period_s)
    track = dead_reckon_roll(estimator, imu.samples)
    return calibrate_rolling_radius(track, distance_m, distance_std_m, config.model.R), imu
