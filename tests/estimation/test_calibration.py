"""Rolling-radius calibration: levelling, the length ratio, its errors, a kinematic roll."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from firmware_py.config.sensors import EncoderSpec, EstimatorParams, ImuSpec
from firmware_py.config.typed import ConfigError
from firmware_py.estimation import ShellEstimator
from firmware_py.estimation.calibration import (
    CalibrationError,
    RollTrack,
    calibrate_rolling_radius,
    dead_reckon_roll,
    level_quat,
)
from firmware_py.model.rotations import quat_to_matrix

from .helpers import BALL, TRUE_R, imu_samples, wxyz


def estimator(scale: float = 1.0) -> ShellEstimator:
    return ShellEstimator(ImuSpec(), EncoderSpec(), BALL,
                          EstimatorParams(rolling_radius_scale=scale), dt=0.002)


# -- levelling --------------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(5))
def test_level_quat_puts_the_accelerometer_reading_on_the_vertical(seed: int) -> None:
    rng = np.random.default_rng(seed)
    Rm = Rotation.random(random_state=seed).as_matrix()
    accel_b = 9.81 * Rm.T @ np.array([0.0, 0.0, 1.0]) + rng.normal(0, 1e-3, 3)
    q = level_quat(accel_b)
    up_body = quat_to_matrix(q).T @ np.array([0.0, 0.0, 1.0])
    np.testing.assert_allclose(up_body, accel_b / np.linalg.norm(accel_b), atol=1e-12)


def test_level_quat_handles_upright_upside_down_and_rejects_nonsense() -> None:
    np.testing.assert_allclose(level_quat(np.array([0.0, 0.0, 9.8])), [1, 0, 0, 0])
    up = quat_to_matrix(level_quat(np.array([0.0, 0.0, -9.8]))).T @ np.array([0, 0, 1.0])
    np.testing.assert_allclose(up, [0.0, 0.0, -1.0], atol=1e-12)
    for bad in ([0.0, 0.0, 0.0], [math.nan, 0.0, 9.8]):
        with pytest.raises(CalibrationError):
            level_quat(np.array(bad))


# -- the length ratio -------------------------------------------------------------------
def track(d: float, radius: float = 0.2, n: int = 50) -> RollTrack:
    s = np.linspace(0.0, 1.0, n)
    positions = np.stack([0.6 * d * s, 0.8 * d * s], axis=1)
    return RollTrack(s * 10.0, positions, np.eye(2) * 1e-4, np.eye(2) * (1e-4 + 4e-6),
                     radius, n, 0)


def test_scale_is_the_ratio_of_measured_to_dead_reckoned_length() -> None:
    cal = calibrate_rolling_radius(track(2.0), 2.1, 0.0, 0.2)
    assert cal.scale == pytest.approx(1.05, rel=1e-12)
    assert cal.radius_m == pytest.approx(0.21, rel=1e-12)
    assert cal.straightness == pytest.approx(1.0, rel=1e-12)
    # a track reckoned with an already calibrated radius: the new scale multiplies it
    again = calibrate_rolling_radius(track(2.0, radius=0.22), 2.1, 0.0, 0.2)
    assert again.scale == pytest.approx(1.1 * 1.05, rel=1e-12)
    # the std: covariance growth 4e-6 m^2 over 2 m, and the tape
    assert cal.scale_std == pytest.approx(1.05 * math.sqrt(4e-6) / 2.0, rel=1e-9)
    taped = calibrate_rolling_radius(track(2.0), 2.1, 0.021, 0.2)
    assert taped.scale_std == pytest.approx(1.05 * math.sqrt(0.01**2 + 1e-6), rel=1e-9)


@pytest.mark.parametrize(("d", "D", "std", "match"), [
    (2.0, 0.0, 0.0, "positive"), (2.0, math.nan, 0.0, "positive"),
    (2.0, 2.0, -1.0, "std"), (0.3, 0.3, 0.0, "too short"), (2.0, 0.4, 0.0, "too short"),
    (2.0, 4.5, 0.0, "disagree"), (2.0, 0.9, 0.0, "disagree"),
])
def test_bad_rolls_are_refused_with_the_reason(d: float, D: float, std: float,
                                               match: str) -> None:
    with pytest.raises(CalibrationError, match=match):
        calibrate_rolling_radius(track(d), D, std, 0.2)


def test_scale_setting_is_validated_and_used() -> None:
    for bad in (0.0, 0.3, 2.5, math.nan):
        with pytest.raises(ConfigError, match="rolling_radius_scale"):
            EstimatorParams(rolling_radius_scale=bad)
    assert estimator(1.05).rolling_radius == pytest.approx(0.21)
    e = estimator()
    e.rolling_radius = 0.205
    assert e.ekf.R_shell == 0.205
    with pytest.raises(ValueError, match="rolling_radius"):
        e.rolling_radius = -1.0


# -- a roll through the estimator -------------------------------------------------------
def test_dead_reckoning_needs_samples_and_a_healthy_estimator() -> None:
    with pytest.raises(CalibrationError, match="fewer than two"):
        dead_reckon_roll(estimator(), [])
    samples, _ = imu_samples(seed=3, duration=1.0)
    with pytest.raises(CalibrationError, match="faulted"):
        # a one-second hole in the IMU stream: the covariance bound faults the estimator
        dead_reckon_roll(estimator(), samples[:10] + [s._replace(t=s.t + 1.0)
                                                     for s in samples[10:]])


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_kinematic_roll_recovers_the_true_radius(seed: int) -> None:
    samples, pos = imu_samples(seed)
    est = estimator()
    roll = dead_reckon_roll(est, samples)
    true_d = float(np.hypot(*(pos[-1] - pos[0])))
    cal = calibrate_rolling_radius(roll, true_d, 0.0, BALL.R)
    # 5 % radius error in, better than 0.3 % out; and the reported std is honest
    assert cal.radius_m == pytest.approx(TRUE_R, rel=3e-3)
    assert abs(cal.scale - TRUE_R / BALL.R) < 5 * cal.scale_std + 1e-4
    assert cal.straightness > 0.99
    # a few accelerometer frames gated while the start's acceleration meets the 5 %
    # radius error of the model: counted, and too few to matter
    assert cal.rejected_frames <= 0.001 * len(samples)
    assert roll.imu_frames == len(samples)


def test_right_model_radius_gives_scale_one() -> None:
    samples, pos = imu_samples(seed=4, R=BALL.R)
    cal = calibrate_rolling_radius(dead_reckon_roll(estimator(), samples),
                                   float(np.hypot(*(pos[-1] - pos[0]))), 0.0, BALL.R)
    assert cal.scale == pytest.approx(1.0, abs=3e-3)


def test_roll_with_a_mounted_imu_levels_through_the_mount() -> None:
    mount = wxyz(Rotation.from_rotvec([0.0, 0.0, math.pi / 2]))
    spec = dataclasses.replace(ImuSpec(), mount_quat=tuple(float(x) for x in mount))
    samples, pos = imu_samples(seed=5, spec=spec)
    est = ShellEstimator(spec, EncoderSpec(), BALL, EstimatorParams(), dt=0.002)
    cal = calibrate_rolling_radius(dead_reckon_roll(est, samples),
                                   float(np.hypot(*(pos[-1] - pos[0]))), 0.0, BALL.R)
    assert cal.radius_m == pytest.approx(TRUE_R, rel=3e-3)
