"""Outputs of the shell estimator: ``Estimate`` snapshots and their ``Health``, and the
position fixes' ``FixStatus``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

__all__ = ["Estimate", "Health", "FixStatus"]

_T = TypeVar("_T")


def build_frozen(cls: type[_T], fields: dict[str, Any]) -> _T:
    """An instance of the frozen dataclass ``cls`` holding ``fields`` (every field, in
    declaration order), equal to ``cls(**fields)``.

    Why: the generated ``__init__`` of a frozen dataclass sets each field through
    ``object.__setattr__``, a few microseconds for the estimator's per-period output;
    filling the instance dictionary at once gives the same object. No validation: the
    caller passes exactly the declared fields.
    """
    obj = object.__new__(cls)
    obj.__dict__.update(fields)
    return obj


@dataclass(frozen=True)
class Health:
    """Health flags and counters of the estimator (docs/api-estimation.md).

    ``fault_reason`` is one of ``"estimator_covariance"`` (a bound on the tilt or
    omega standard deviation exceeded, e.g. after too long without IMU frames),
    ``"estimator_gating"`` (too many consecutive gated-out IMU frames) or
    ``"estimator_nonfinite"``; it latches until ``reset``.
    """

    ok: bool
    fault_reason: str | None
    imu_stale: bool
    encoders_stale: bool
    yaw_drift: bool
    imu_frames: int
    missed_periods: int
    rejected_nonfinite: int
    rejected_saturated: int
    rejected_gate_gyro: int
    rejected_gate_accel: int
    rejected_gate_mag: int
    rejected_encoders: int
    gyro_reacquired: int


@dataclass(frozen=True)
class Estimate:
    """One estimator output (arrays are copies).

    quat (4,) body -> world; omega, alpha (3,) world [rad/s, rad/s^2]; position (2,)
    (u_b, v_b) [m]; chart (5,) contact coordinates x of eq. (1); q, dq (2,) pendulum
    [rad, rad/s]; gyro_bias, accel_bias (3,) sensor frame; cov (17, 17) error-state
    covariance in the order ``[dtheta, omega, alpha, b_g, b_a, pos]`` (biases in the
    body frame); tilt_std, yaw_std [rad].
    """

    t: float
    quat: np.ndarray
    omega: np.ndarray
    alpha: np.ndarray
    position: np.ndarray
    chart: np.ndarray
    chart_margin: float
    q: np.ndarray
    dq: np.ndarray
    gyro_bias: np.ndarray
    accel_bias: np.ndarray
    cov: np.ndarray
    tilt_std: float
    yaw_std: float
    health: Health


@dataclass(frozen=True)
class FixStatus:
    """Counters and flags of the fix fusion.

    accepted, rejected_gate (outside the gate; a fix that opens the covariance, see
    ``reacquire_after``, and then fits counts as accepted), late (older than ``max_age_s``
    or than the history),
    invalid (non-finite, negative std, capture in the future), aligning (collected for
    the alignment, not applied), reacquired (covariance inflations); degraded: no
    accepted fix for ``degraded_after_s``; since_fix_s: time since the last accepted
    fix's capture (since the start if none); radius_scale and its std.
    """

    accepted: int
    rejected_gate: int
    late: int
    invalid: int
    aligning: int
    reacquired: int
    degraded: bool
    aligned: bool
    since_fix_s: float
    radius_scale: float
    radius_scale_std: float
    alignment_origin: tuple[float, float]
    alignment_heading: float
