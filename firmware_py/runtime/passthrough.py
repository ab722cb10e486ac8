"""Pass-through estimator stage: sensor values straight into the law's measured state.

A stand-in with the call pattern of :class:`firmware_py.estimation.ShellEstimator`
(``predict``, ``update_imu``, ``update_encoders``, ``estimate``), selected with
``[runtime] estimator = "passthrough"``. It does no filtering: the gyro reading, turned
into the world frame, *is* omega; orientation is its integral (trapezoidal in omega,
``q_k = exp(omega_mid dt) q_{k-1}``, eq. ``R' = hat(omega) R``) and the position is the
integral of the rolling constraint ``(u_b', v_b') = (R w2, -R w1)`` (eq. 1). The
accelerometer is ignored, so tilt drifts with any gyro bias: use it with an ideal
(noise-free) IMU, e.g. to compare the HIL loop with the offline simulation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from firmware_py.model.kinematics import chart_margin, quat_to_chart
from firmware_py.model.rotations import quat_integrate_world, quat_rotate

__all__ = ["PassThroughEstimator", "PassThroughEstimate", "PassThroughHealth"]


@dataclass(frozen=True)
class PassThroughHealth:
    """``ok`` is False once a non-finite value reached the state."""

    ok: bool
    fault_reason: str | None


@dataclass(frozen=True)
class PassThroughEstimate:
    """Snapshot: quat (4,) body->world, omega (3,) world [rad/s], position (2,) [m],
    chart (5,) = (u_b, v_b, u_o, v_o, psi), q, dq (2,) pendulum [rad, rad/s]."""

    t: float
    quat: np.ndarray
    omega: np.ndarray
    position: np.ndarray
    chart: np.ndarray
    chart_margin: float
    q: np.ndarray
    dq: np.ndarray
    health: PassThroughHealth


class PassThroughEstimator:
    """Integrates the gyro; reports encoders as they are.

    Parameters
    ----------
    R : rolling radius [m] (the model's R times ``[estimator] rolling_radius_scale``).
    mount_quat : (4,) sensor -> body rotation of the IMU.
    quat0 : (4,) initial shell orientation, body -> world.
    position0 : (2,) initial centre position [m].
    """

    def __init__(self, R: float, mount_quat: np.ndarray | tuple[float, ...] = (1, 0, 0, 0),
                 quat0: np.ndarray | tuple[float, ...] = (1, 0, 0, 0),
                 position0: np.ndarray | tuple[float, ...] = (0, 0)) -> None:
        self.R = float(R)
        self.mount = np.ascontiguousarray(mount_quat, dtype=float)
        self.reset(quat0, position0)

    def reset(self, quat0: np.ndarray | tuple[float, ...] = (1, 0, 0, 0),
              position0: np.ndarray | tuple[float, ...] = (0, 0)) -> None:
        self.quat = np.ascontiguousarray(quat0, dtype=float)
        self.position = np.array(position0, dtype=float)
        self.omega = np.zeros(3)
        self.q = np.zeros(2)
        self.dq = np.zeros(2)
        self.t = 0.0
        self._t_imu: float | None = None
        self._fault: str | None = None

    @property
    def fault_reason(self) -> str | None:
        """The latched fault, as the EKF's ``fault_reason`` (None: healthy)."""
        return self._fault

    def predict(self, dt: float) -> None:
        """Advance the filter clock (the integration itself happens on gyro samples)."""
        self.t += dt

    def update_imu(self, gyro: np.ndarray, accel: np.ndarray, t: float,
                   mag: np.ndarray | None = None) -> None:
        """Integrate orientation and position from the previous gyro sample to ``t``."""
        gyro = np.ascontiguousarray(gyro, dtype=float)
        if not np.all(np.isfinite(gyro)):
            self._fault = "estimator_nonfinite"
            return
        body = quat_rotate(self.mount, gyro)
        if self._t_imu is None:
            self.omega = quat_rotate(self.quat, body)
        else:
            dt = t - self._t_imu
            # world omega at t uses the orientation at t: one fixed-point pass suffices
            guess = quat_integrate_world(self.quat, self.omega, dt)
            w_new = quat_rotate(guess, body)
            w_mid = 0.5 * (self.omega + w_new)
            self.quat = quat_integrate_world(self.quat, np.ascontiguousarray(w_mid), dt)
            self.position[0] += dt * self.R * w_mid[1]
            self.position[1] -= dt * self.R * w_mid[0]
            self.omega = quat_rotate(self.quat, body)
        self._t_imu = t

    def update_encoders(self, q: np.ndarray, dq: np.ndarray, t: float) -> None:
        """Take the pendulum angles and rates as they are."""
        self.q = np.array(q, dtype=float)
        self.dq = np.array(dq, dtype=float)

    def measured_state(self, out: np.ndarray) -> str | None:
        """``out`` (12,) <- (chart, omega, q, dq) of :meth:`estimate`; returns the fault
        reason (``out`` untouched) or None, as ``ShellEstimator.measured_state``."""
        est = self.estimate()
        if not est.health.ok:
            return est.health.fault_reason or "estimator_nonfinite"
        np.concatenate((est.chart, est.omega, est.q, est.dq), out=out)
        return None

    def estimate(self) -> PassThroughEstimate:
        chart = np.empty(5)
        chart[0:2] = self.position
        chart[2:5] = quat_to_chart(self.quat)
        ok = self._fault is None and math.isfinite(float(chart.sum() + self.omega.sum()))
        return PassThroughEstimate(
            t=self.t, quat=self.quat.copy(), omega=self.omega.copy(),
            position=self.position.copy(), chart=chart, chart_margin=chart_margin(chart[3]),
            q=self.q.copy(), dq=self.dq.copy(),
            health=PassThroughHealth(ok, None if ok else (self._fault or "estimator_nonfinite")),
        )
