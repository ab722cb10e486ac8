"""Sensor datasheets and estimator settings: the [imu], [encoders] and [estimator] tables.

``ImuSpec`` and ``EncoderSpec`` are the one description of the sensors: the bench's
emulator simulates its measurements from them and the estimator derives its noise
covariances from the same figures (docs/estimation.md, "Tuning").  One convention
turns densities into per-sample figures for both sides:

* white noise of density ``N`` sampled at ``rate_hz``: ``sigma = N * sqrt(rate_hz)``;
* bias random walk ``K`` over a step ``dt``: ``sigma_b = K * sqrt(dt)``;
* quantisation with step ``lsb``: extra variance ``lsb**2 / 12``.

Defaults are the figures of a typical MEMS IMU (BMI088-class) and a 14-bit encoder.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from firmware_py.config.typed import require

__all__ = ["ImuSpec", "EncoderSpec", "EstimatorParams", "white_sample_std"]


def white_sample_std(density: float, rate_hz: float, lsb: float = 0.0) -> float:
    """Per-sample standard deviation of white noise of ``density`` [unit/sqrt(Hz)]
    sampled at ``rate_hz``, with quantisation step ``lsb`` added as ``lsb^2/12``."""
    return math.sqrt(density**2 * rate_hz + lsb**2 / 12.0)


def _positive(where: str, value: float) -> None:
    require(value > 0.0, where, f"must be > 0, got {value!r}")


def _non_negative(where: str, value: float) -> None:
    require(value >= 0.0, where, f"must be >= 0, got {value!r}")


@dataclass(frozen=True)
class ImuSpec:
    """Datasheet of the shell-mounted IMU ([imu] table). Units: SI, field in uT.

    ``lever_arm`` is the IMU position from the shell centre in the body frame [m];
    ``mount_quat`` (w, x, y, z) rotates sensor-frame vectors into the body frame.
    """

    rate_hz: float = 500.0
    gyro_noise_density: float = 2.4e-4
    gyro_bias_initial: float = 5.0e-3
    gyro_bias_random_walk: float = 2.0e-5
    gyro_range: float = 34.9
    gyro_lsb: float = 1.065e-3
    accel_noise_density: float = 1.7e-3
    accel_bias_initial: float = 0.05
    accel_bias_random_walk: float = 4.0e-4
    accel_range: float = 58.8
    accel_lsb: float = 1.8e-3
    lever_arm: tuple[float, float, float] = (0.03, -0.02, 0.12)
    mount_quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    magnetometer: bool = False
    mag_noise_std: float = 0.3
    mag_field: tuple[float, float, float] = (0.0, 20.0, -45.0)

    def __post_init__(self) -> None:
        for name in ("rate_hz", "gyro_noise_density", "gyro_range", "accel_noise_density",
                     "accel_range", "mag_noise_std"):
            _positive(name, getattr(self, name))
        for name in ("gyro_bias_initial", "gyro_bias_random_walk", "gyro_lsb",
                     "accel_bias_initial", "accel_bias_random_walk", "accel_lsb"):
            _non_negative(name, getattr(self, name))
        norm = math.sqrt(sum(c * c for c in self.mount_quat))
        require(abs(norm - 1.0) < 1e-6, "mount_quat", f"must be a unit quaternion, norm {norm}")
        require(math.hypot(*self.mag_field) > 0.0, "mag_field", "must not be zero")
        require(self.gyro_lsb < 0.01 * self.gyro_range, "gyro_lsb", "must be << gyro_range")
        require(self.accel_lsb < 0.01 * self.accel_range, "accel_lsb", "must be << accel_range")

    @property
    def dt(self) -> float:
        """Output period [s]."""
        return 1.0 / self.rate_hz

    @property
    def gyro_sample_std(self) -> float:
        """Per-sample gyro noise std [rad/s] (white noise + quantisation)."""
        return white_sample_std(self.gyro_noise_density, self.rate_hz, self.gyro_lsb)

    @property
    def accel_sample_std(self) -> float:
        """Per-sample accelerometer noise std [m/s^2] (white noise + quantisation)."""
        return white_sample_std(self.accel_noise_density, self.rate_hz, self.accel_lsb)


@dataclass(frozen=True)
class EncoderSpec:
    """Datasheet of the pendulum motor encoders ([encoders] table)."""

    rate_hz: float = 500.0
    counts_per_rev: int = 16384
    rate_noise_std: float = 5.0e-3
    rate_range: float = 60.0

    def __post_init__(self) -> None:
        _positive("rate_hz", self.rate_hz)
        require(self.counts_per_rev > 0, "counts_per_rev", f"must be > 0, got "
                f"{self.counts_per_rev!r}")
        _non_negative("rate_noise_std", self.rate_noise_std)
        _positive("rate_range", self.rate_range)

    @property
    def angle_lsb(self) -> float:
        """Angle quantisation step [rad]."""
        return 2.0 * math.pi / self.counts_per_rev


@dataclass(frozen=True)
class EstimatorParams:
    """Settings of the shell estimator ([estimator] table) that are not sensor figures.

    ``angular_jerk_psd`` [rad^2/s^5] is the motion model: the angular acceleration is a
    random walk driven by white jerk of this density. Gating uses the chi-square
    quantile ``gate_probability`` for each 3-vector measurement. Bounds in rad, rad/s,
    s; initial standard deviations in rad, rad/s, rad/s^2, m.

    ``rolling_radius_scale`` multiplies the model's shell radius ``R`` in the rolling
    constraint and the accelerometer model (the effective rolling radius, like
    ``wheel_radius_multiplier`` of a wheel odometry): 1 uses the design radius; a value
    measured by a calibration roll (``firmware-py calibrate-radius``, docs/estimation.md)
    removes the dead-reckoning drift a radius error causes.

    ``gyro_reacquire_after`` consecutive gated gyro frames open the rate and angular
    acceleration covariances by ``reacquire_omega_std`` [rad/s], ``reacquire_alpha_std``
    [rad/s^2] and retry the frame's gyro (``firmware_py.estimation.reacquire``: a slip
    transient; 0 never); ``gate_fault_count`` consecutive gated frames still fault.
    """

    angular_jerk_psd: float = 100.0
    rolling_radius_scale: float = 1.0
    gate_probability: float = 0.9999
    gate_fault_count: int = 50
    gyro_reacquire_after: int = 5
    reacquire_omega_std: float = 0.5
    reacquire_alpha_std: float = 20.0
    stale_imu_s: float = 0.02
    stale_encoders_s: float = 0.02
    max_tilt_std: float = 0.1
    max_omega_std: float = 1.0
    max_yaw_std: float = 0.35
    initial_tilt_std: float = 0.05
    initial_yaw_std: float = 0.05
    initial_omega_std: float = 0.05
    initial_alpha_std: float = 0.5
    initial_position_std: float = 0.01

    def __post_init__(self) -> None:
        _positive("angular_jerk_psd", self.angular_jerk_psd)
        require(math.isfinite(self.rolling_radius_scale)
                and 0.5 <= self.rolling_radius_scale <= 2.0, "rolling_radius_scale",
                f"must be in [0.5, 2] (a calibration of the design radius), "
                f"got {self.rolling_radius_scale!r}")
        require(0.5 < self.gate_probability < 1.0, "gate_probability",
                f"must be in (0.5, 1), got {self.gate_probability!r}")
        require(self.gate_fault_count >= 1, "gate_fault_count",
                f"must be >= 1, got {self.gate_fault_count!r}")
        require(self.gyro_reacquire_after >= 0, "gyro_reacquire_after",
                f"must be >= 0 (0: never), got {self.gyro_reacquire_after!r}")
        _positive("reacquire_omega_std", self.reacquire_omega_std)
        _positive("reacquire_alpha_std", self.reacquire_alpha_std)
        for name in ("stale_imu_s", "stale_encoders_s", "max_tilt_std", "max_omega_std",
                     "max_yaw_std", "initial_tilt_std", "initial_yaw_std", "initial_omega_std",
                     "initial_alpha_std", "initial_position_std"):
            _positive(name, getattr(self, name))
