"""Rolling-radius calibration from a roll between two measured marks.

The estimator dead-reckons the shell's centre with the rolling constraint of
Montana's eq. (1),

    p(t) = p(0) + R_used * integral_0^t (omega_y, -omega_x) dt,

which is linear in the radius ``R_used = s_used * R_model``. Roll the robot from one
floor mark to another a tape-measured distance ``D`` apart, dead-reckon the roll from
the recorded IMU frames, and the effective rolling radius follows from the ratio of
the two lengths (``[estimator] rolling_radius_scale``):

    s = s_used * D / |p(T) - p(0)|                                  (calibration)

It calibrates whatever scales the whole dead-reckoned path: the shell's rolling radius
as it sits on that floor (a soft shell or a carpet rolls on a smaller radius than the
drawing's), and a gyro scale-factor error. It does not see slip. The path need not be
straight (lengths are compared, not directions), but a straight roll gives the most
displacement per unit of gyro noise. Its standard deviation combines the tape's and the
growth of the position covariance over the roll projected on the displacement,

    (sigma_s / s)^2 = (sigma_D / D)^2 + u^T (P_pos(T) - P_pos(0)) u / d^2,

``u`` the unit displacement, ``d`` its length (the increment of a random walk's
covariance; the start's own uncertainty does not enter a difference of positions).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from firmware_py.estimation.estimator import ShellEstimator
from firmware_py.model.rotations import quat_exp, quat_to_matrix

__all__ = [
    "CalibrationError",
    "ImuSample",
    "RadiusCalibration",
    "RollTrack",
    "calibrate_rolling_radius",
    "dead_reckon_roll",
    "level_quat",
]

#: Default shortest dead-reckoned displacement accepted for a calibration [m].
MIN_DISTANCE_M = 0.5


class CalibrationError(ValueError):
    """The roll cannot give a radius (too short, no IMU data, implausible ratio...)."""


class ImuSample(NamedTuple):
    """One IMU period: timestamp [s], sensor-frame gyro [rad/s] and accel [m/s^2]."""

    t: float
    gyro: np.ndarray
    accel: np.ndarray


@dataclass(frozen=True)
class RollTrack:
    """The dead reckoning of one roll (positions in the estimator's frame, yaw arbitrary).

    ``positions`` (N, 2) [m] after each IMU sample, ``times`` (N,) [s];
    ``cov_start`` / ``cov_end`` the (2, 2) position covariances at the two ends;
    ``radius_m`` the rolling radius the reckoning used; ``imu_frames`` fused and
    ``rejected`` frames (non-finite, saturated or gated, as the estimator counts them).
    """

    times: np.ndarray
    positions: np.ndarray
    cov_start: np.ndarray
    cov_end: np.ndarray
    radius_m: float
    imu_frames: int
    rejected: int

    @property
    def displacement_m(self) -> float:
        """|p(T) - p(0)| [m]."""
        return float(np.hypot(*(self.positions[-1] - self.positions[0])))

    @property
    def path_length_m(self) -> float:
        """Length of the dead-reckoned path [m] (>= the displacement)."""
        return float(np.sum(np.hypot(*np.diff(self.positions, axis=0).T)))


@dataclass(frozen=True)
class RadiusCalibration:
    """Result of :func:`calibrate_rolling_radius`.

    ``scale`` is the value for ``[estimator] rolling_radius_scale``; ``radius_m`` the
    effective rolling radius it gives; ``scale_std`` its standard deviation (module
    docstring); ``straightness`` displacement / path length (1 for a straight roll).
    """

    scale: float
    scale_std: float
    radius_m: float
    model_radius_m: float
    measured_distance_m: float
    dead_reckoned_distance_m: float
    path_length_m: float
    straightness: float
    duration_s: float
    imu_frames: int
    rejected_frames: int

    def as_dict(self) -> dict[str, float | int]:
        """Plain dict (the CLI's JSON)."""
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def level_quat(accel_b: np.ndarray) -> np.ndarray:
    """Body -> world quaternion (w, x, y, z) of a shell at rest whose body-frame specific
    force is ``accel_b``: the smallest rotation taking ``accel_b / |accel_b|`` to the world
    vertical ``e_z`` (at rest the accelerometer reads ``g R^T e_z``); yaw is zero.
    """
    a = np.asarray(accel_b, dtype=float)
    n = float(np.linalg.norm(a))
    if not (math.isfinite(n) and n > 0.0):
        raise CalibrationError(f"cannot level on accelerometer reading {a.tolist()!r}")
    up = a / n
    axis = np.cross(up, (0.0, 0.0, 1.0))
    s = float(np.linalg.norm(axis))
    angle = math.atan2(s, float(up[2]))
    if s < 1e-12:
        if up[2] > 0.0:
            return np.array([1.0, 0.0, 0.0, 0.0])
        return np.array([0.0, 1.0, 0.0, 0.0])  # upside down: half a turn about x
    return quat_exp(axis / s * angle)


def dead_reckon_roll(estimator: ShellEstimator, samples: Iterable[ImuSample]) -> RollTrack:
    """Run ``estimator`` over the IMU samples of a roll that starts at rest.

    The estimator is reset at the first sample: levelled on its accelerometer reading
    (:func:`level_quat`, through the IMU mount), position zero, rate zero. Each further
    sample is one ``predict`` over the time since the last plus ``update_imu``.
    """
    times: list[float] = []
    positions: list[np.ndarray] = []
    cov_start: np.ndarray | None = None
    mount = quat_to_matrix(np.asarray(estimator.imu.mount_quat, dtype=float))
    t_last: float | None = None
    blocks = estimator.blocks["position"]
    for sample in samples:
        t = float(sample.t)
        if t_last is None:
            estimator.reset(level_quat(mount @ np.asarray(sample.accel, dtype=float)),
                            (0.0, 0.0), (0.0, 0.0, 0.0))
            estimator.update_imu(sample.gyro, sample.accel, t)
            est = estimator.estimate()
            cov_start = est.cov[blocks, blocks].copy()
        else:
            if t <= t_last:
                continue
            estimator.predict(t - t_last)
            estimator.update_imu(sample.gyro, sample.accel, t)
            est = estimator.estimate()
        t_last = t
        times.append(t)
        positions.append(est.position)
    if cov_start is None or len(times) < 2:
        raise CalibrationError("the roll holds fewer than two IMU samples")
    health = estimator.health()
    if not health.ok:
        raise CalibrationError(f"the estimator faulted during the roll: {health.fault_reason}")
    rejected = (health.rejected_nonfinite + health.rejected_saturated
                + health.rejected_gate_gyro + health.rejected_gate_accel)
    return RollTrack(np.array(times), np.array(positions), cov_start,
                     est.cov[blocks, blocks].copy(), estimator.rolling_radius,
                     health.imu_frames, rejected)


def calibrate_rolling_radius(track: RollTrack, measured_distance_m: float,
                             distance_std_m: float, model_radius_m: float,
                             min_distance_m: float = MIN_DISTANCE_M) -> RadiusCalibration:
    """Rolling-radius scale from a dead-reckoned roll and the tape-measured distance
    between its start and end marks (module docstring, "calibration").

    Raises :class:`CalibrationError` for a non-positive or non-finite distance, a roll
    shorter than ``min_distance_m`` (dead-reckoned or measured) or a scale outside
    [0.5, 2] (the marks and the roll disagree: wrong marks, slip, or a broken IMU).
    """
    D = float(measured_distance_m)
    sD = float(distance_std_m)
    if not (math.isfinite(D) and D > 0.0):
        raise CalibrationError(f"measured distance must be positive and finite, got {D!r}")
    if not (math.isfinite(sD) and sD >= 0.0):
        raise CalibrationError(f"distance std must be >= 0 and finite, got {sD!r}")
    if not (math.isfinite(model_radius_m) and model_radius_m > 0.0):
        raise CalibrationError(f"model radius must be positive, got {model_radius_m!r}")
    d_vec = track.positions[-1] - track.positions[0]
    d = float(np.hypot(*d_vec))
    if not math.isfinite(d):
        raise CalibrationError("the dead-reckoned displacement is not finite")
    if min(d, D) < min_distance_m:
        raise CalibrationError(
            f"roll too short: dead-reckoned {d:.3f} m, measured {D:.3f} m "
            f"(at least {min_distance_m} m is needed)")
    scale_used = track.radius_m / model_radius_m
    scale = scale_used * D / d
    if not 0.5 <= scale <= 2.0:
        raise CalibrationError(
            f"scale {scale:.3f} outside [0.5, 2]: the marks ({D:.3f} m) and the dead "
            f"reckoning ({d:.3f} m) disagree (wrong marks, slip, or the IMU)")
    u = d_vec / d
    var_d = max(float(u @ (track.cov_end - track.cov_start) @ u), 0.0)
    rel_std = math.sqrt((sD / D) ** 2 + var_d / d**2)
    path = track.path_length_m
    return RadiusCalibration(
        scale=scale, scale_std=scale * rel_std, radius_m=scale * model_radius_m,
        model_radius_m=float(model_radius_m), measured_distance_m=D,
        dead_reckoned_distance_m=d, path_length_m=path,
        straightness=d / path if path > 0.0 else 1.0,
        duration_s=float(track.times[-1] - track.times[0]),
        imu_frames=track.imu_frames, rejected_frames=track.rejected)
