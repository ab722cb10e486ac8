"""Error-state (multiplicative) EKF of the rolling shell on filterpy's ExtendedKalmanFilter.

Why an error state: the orientation is a unit quaternion (4 numbers, 3 degrees of
freedom).  The filter's ``P`` is over a 3-vector world-frame rotation error
``dtheta`` (``R_true = Exp(dtheta) R_hat``), so it never carries the singular
direction along the quaternion and the quaternion stays a rotation exactly (the error
is folded in by quaternion multiplication, not added and renormalised).

Why ``predict`` and ``update`` are overridden: filterpy's ``predict`` propagates a
state linearly (``x = F x``), but the nominal state moves on the rotation group
(``q <- q (x) Exp(omega_b dt)``), and its ``update`` adds ``K y`` to ``x``.  Here
``self.x`` is the error-state mean, zero between steps; the nominal state lives in
``self.nominal`` and each update injects the correction multiplicatively and resets
``x``.  Both hot paths run in compiled kernels (``kernels.py``) with closed-form
Jacobians and preallocated arrays; filterpy's ``P``, ``F`` (last transition), ``H`` and
``S`` (last update) keep their meaning for inspection; the discrete process noise is
built inside the kernel from the PSDs (``self.Q`` is unused), ``y`` and ``K`` are set
by the generic update only.  The generic ``update(z, HJacobian, Hx, R)`` is
kept, error-state style, for extra measurements.

Sensors enter as measurements, not inputs (the gyro too): the accelerometer model
needs omega and its derivative alpha, so both are states and the gyro's white noise
is measurement noise ``R``, not process noise.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from firmware_py.estimation import kernels as K
from firmware_py.estimation.filterpy_base import ExtendedKalmanFilter
from firmware_py.estimation.kernels import N_ERR, N_NOM

__all__ = ["ShellEKF", "SLICE"]

#: Error-state blocks (index ranges into P).
SLICE = {
    "theta": slice(0, 3),
    "omega": slice(3, 6),
    "alpha": slice(6, 9),
    "gyro_bias": slice(9, 12),
    "accel_bias": slice(12, 15),
    "position": slice(15, 17),
}


class ShellEKF(ExtendedKalmanFilter):
    """The 17-state error-state EKF (kernels.py documents the models).

    Parameters
    ----------
    R_shell, g : shell radius [m], gravity [m/s^2].
    lever_arm : (3,) IMU position from the shell centre, body frame [m].
    gyro_var, accel_var, mag_var : per-sample measurement variances.
    mag_field : (3,) world field [uT].
    jerk_psd : angular jerk PSD [rad^2/s^5].
    gyro_rw_psd, accel_rw_psd : bias random-walk PSDs (random walk squared).
    gate : chi-square threshold (3 degrees of freedom).
    """

    def __init__(self, R_shell: float, g: float, lever_arm: np.ndarray, gyro_var: float,
                 accel_var: float, mag_var: float, mag_field: np.ndarray, jerk_psd: float,
                 gyro_rw_psd: float, accel_rw_psd: float, gate: float) -> None:
        super().__init__(dim_x=N_ERR, dim_z=3)
        self.R_shell = float(R_shell)
        self.g = float(g)
        self.lever_arm = np.ascontiguousarray(lever_arm, dtype=float)
        self.mag_field = np.ascontiguousarray(mag_field, dtype=float)
        self.gyro_var = float(gyro_var)
        self.accel_var = float(accel_var)
        self.mag_var = float(mag_var)
        self.jerk_psd = float(jerk_psd)
        self.gyro_rw_psd = float(gyro_rw_psd)
        self.accel_rw_psd = float(accel_rw_psd)
        self.gate = float(gate)
        self.nominal = np.zeros(N_NOM)
        self.nominal[0] = 1.0
        self.P = np.eye(N_ERR)
        self.F = np.eye(N_ERR)
        # work arrays of the compiled updates (the generic update may rebind H and S)
        self._H3 = np.zeros((3, N_ERR))
        self._S3 = np.zeros((3, 3))
        self.H = self._H3
        self.S = self._S3
        self.R = np.eye(3) * self.gyro_var
        self.d2 = np.full(2, np.nan)  # last gyro / accel squared Mahalanobis distances
        self._h = np.zeros(3)
        self._y = np.zeros(3)

    # -- propagation ---------------------------------------------------------------
    def predict(self, dt: float = 0.0, u: object = None) -> None:  # noqa: ARG002
        """Propagate the nominal state and ``P`` by ``dt`` [s] (``u`` is unused)."""
        K.predict_kernel(self.nominal, self.P, float(dt), self.R_shell, self.jerk_psd,
                         self.gyro_rw_psd, self.accel_rw_psd, self.F)

    # -- fast sensor updates (body-frame readings) --------------------------------
    def update_imu(self, gyro_b: np.ndarray, accel_b: np.ndarray, use_gyro: bool,
                   use_accel: bool) -> int:
        """Sequential gyro/accel update; returns the accepted bit mask (1 gyro, 2 accel)."""
        return K.imu_update_kernel(self.nominal, self.P, gyro_b, accel_b, use_gyro, use_accel,
                                   self.gyro_var, self.accel_var, self.gate, self.lever_arm,
                                   self.R_shell, self.g, self._H3, self._S3, self.d2)

    def update_imu_frame(self, gyro_s: np.ndarray, accel_s: np.ndarray, mount: np.ndarray,
                         sat_g: float, sat_a: float) -> int:
        """Raw sensor-frame frame: validation, mount rotation, gyro/accel update in one
        compiled call; returns the ``kernels.ST_*`` status bits."""
        return K.imu_frame_kernel(self.nominal, self.P, gyro_s, accel_s, mount, sat_g, sat_a,
                                  self.gyro_var, self.accel_var, self.gate, self.lever_arm,
                                  self.R_shell, self.g, self._H3, self._S3, self.d2)

    def update_mag(self, mag_b: np.ndarray) -> bool:
        """Magnetometer update with a body-frame reading [uT]; True if accepted."""
        K.mag_model(self.nominal, self.mag_field, self._h, self._H3)
        np.subtract(mag_b, self._h, out=self._y)
        d2 = K.update3(self.nominal, self.P, self._y, self._H3, self.mag_var, self.gate, self._S3)
        self._mahalanobis = float(np.sqrt(d2)) if np.isfinite(d2) else None
        return bool(d2 <= self.gate)

    # -- generic error-state update (filterpy signature) ---------------------------
    def update(self, z: np.ndarray, HJacobian: Callable, Hx: Callable,  # noqa: N803
               R: np.ndarray | float | None = None, args: tuple = (), hx_args: tuple = (),
               residual: Callable = np.subtract) -> None:
        """filterpy's ``update`` in error-state form.

        ``HJacobian(nominal, *args)`` returns H (m, 17) with respect to the error state,
        ``Hx(nominal, *hx_args)`` the predicted measurement (m,). The correction is
        injected into the nominal state and ``x`` reset to zero. No gating here.
        """
        z = np.asarray(z, dtype=float).reshape(-1)
        H = np.atleast_2d(HJacobian(self.nominal, *args))
        Rm = self.R if R is None else (np.eye(len(z)) * R if np.isscalar(R) else R)
        PHt = self.P @ H.T
        self.S = H @ PHt + Rm
        self.SI = np.linalg.inv(self.S)
        self.K = PHt @ self.SI
        self.y = residual(z, np.asarray(Hx(self.nominal, *hx_args), dtype=float).reshape(-1))
        dx = self.K @ self.y
        I_KH = np.eye(N_ERR) - self.K @ H
        self.P = np.ascontiguousarray(I_KH @ self.P @ I_KH.T + self.K @ Rm @ self.K.T)
        K.inject(self.nominal, dx)
        self.x = np.zeros((N_ERR, 1))
        self.z = z.copy()

    def predict_update(self, *args: object, **kwargs: object) -> None:
        """Not supported: the nominal propagation needs ``predict(dt)``; call it and then
        the update you need."""
        raise NotImplementedError("call predict(dt) then update_imu/update_mag/update")
