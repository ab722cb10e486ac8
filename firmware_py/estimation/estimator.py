"""The shell estimator the controller calls every period: validation, tuning, health.

``ShellEstimator`` wraps :class:`ShellEKF` with what a robot needs around a filter:
readings with NaN/Inf or at full scale are rejected and counted, innovations are
gated (chi-square, 3 degrees of freedom), a period without an IMU frame is
predict-only with a growing covariance, and bounds on that covariance raise a latched
fault.  Without a magnetometer yaw is unobservable up to what the rolling motion
reveals: its standard deviation is reported and flagged past ``max_yaw_std``.

Tuning from the datasheet (docs/estimation.md, "Tuning"): measurement variances are
the per-sample variances of :class:`ImuSpec` (density^2 * rate + lsb^2/12), bias
random-walk PSDs are the squared random-walk figures, the initial bias covariances
the squared turn-on figures.  Only the motion model (``angular_jerk_psd``) and the
bounds come from :class:`EstimatorParams`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from firmware_py.config.sensors import EncoderSpec, EstimatorParams, ImuSpec
from firmware_py.estimation.ekf import SLICE, ShellEKF
from firmware_py.estimation.gates import chi2_quantile
from firmware_py.estimation.kernels import (
    ST_ACCEL_ACCEPTED,
    ST_ACCEL_GATED,
    ST_ACCEL_SATURATED,
    ST_GYRO_ACCEPTED,
    ST_GYRO_GATED,
    ST_GYRO_SATURATED,
    ST_NONFINITE,
    health_kernel,
    period_kernel,
    world_cov,
)
from firmware_py.estimation.measured import measured_state_kernel
from firmware_py.estimation.reacquire import gyro_reacquire_kernel
from firmware_py.estimation.types import Estimate, Health, build_frozen
from firmware_py.model.kinematics import chart_margin, matrix_to_chart
from firmware_py.model.params import BallParams
from firmware_py.model.rotations import quat_normalize, quat_to_matrix

__all__ = ["ShellEstimator"]


_F64 = np.dtype(np.float64)
#: an IMU frame whose gyro and accelerometer readings were both fused, nothing else
_ST_BOTH_ACCEPTED = ST_GYRO_ACCEPTED | ST_ACCEL_ACCEPTED


def _vec3(v: np.ndarray | Sequence[float]) -> np.ndarray | None:
    """A C-contiguous float64 (3,) view/copy of ``v``, or None if it is not a 3-vector."""
    # identity, not equality, on the dtype: an equal but distinct dtype (e.g. big-endian)
    # merely takes the converting branch, which yields the same values
    if type(v) is not np.ndarray or v.dtype is not _F64 or not v.flags.c_contiguous:
        try:
            v = np.ascontiguousarray(v, dtype=np.float64)
        except (TypeError, ValueError):
            return None
    return v if v.shape == (3,) else None


class ShellEstimator:
    """Shell orientation, angular velocity and rolling position from IMU and encoders.

    Parameters
    ----------
    imu, encoders : the sensor datasheets (the emulator simulates the same ones).
    params : ball parameters (shell radius ``R`` for the rolling constraint, ``g``).
    estimator : motion model and health bounds.
    dt : nominal control period [s] (used by ``predict()`` without argument).
    quat0 : (4,) initial orientation body -> world; position0 : (2,) [m].
    """

    def __init__(self, imu: ImuSpec, encoders: EncoderSpec, params: BallParams,
                 estimator: EstimatorParams | None = None, dt: float = 0.002,
                 quat0: Sequence[float] = (1.0, 0.0, 0.0, 0.0),
                 position0: Sequence[float] = (0.0, 0.0),
                 omega0: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be a positive finite period, got {dt!r}")
        self.imu = imu
        self.encoders = encoders
        self.params = params
        self.cfg = estimator if estimator is not None else EstimatorParams()
        self.dt = float(dt)
        self._mount = np.ascontiguousarray(quat_to_matrix(np.asarray(imu.mount_quat, float)))
        self._mount_T = self._mount.T
        gate = chi2_quantile(self.cfg.gate_probability, 3)
        self.ekf = ShellEKF(
            R_shell=params.R * self.cfg.rolling_radius_scale, g=params.g,
            lever_arm=np.asarray(imu.lever_arm, float),
            gyro_var=imu.gyro_sample_std**2, accel_var=imu.accel_sample_std**2,
            mag_var=imu.mag_noise_std**2, mag_field=np.asarray(imu.mag_field, float),
            jerk_psd=self.cfg.angular_jerk_psd, gyro_rw_psd=imu.gyro_bias_random_walk**2,
            accel_rw_psd=imu.accel_bias_random_walk**2, gate=gate)
        self._gyro_b = np.zeros(3)
        self._accel_b = np.zeros(3)
        self._mag_b = np.zeros(3)
        self._sat_g = imu.gyro_range - 0.5 * imu.gyro_lsb
        self._sat_a = imu.accel_range - 0.5 * imu.accel_lsb
        self._max_tilt_var = self.cfg.max_tilt_std**2
        self._max_omega_var = self.cfg.max_omega_std**2
        self._reacq_omega_var = self.cfg.reacquire_omega_std**2
        self._reacq_alpha_var = self.cfg.reacquire_alpha_std**2
        self.reset(quat0, position0, omega0)

    def reset(self, quat0: Sequence[float] = (1.0, 0.0, 0.0, 0.0),
              position0: Sequence[float] = (0.0, 0.0),
              omega0: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        """Re-initialise state, covariance, counters and the latched fault.

        ``omega0`` (3,) world [rad/s], e.g. the first gyro reading rotated to the world.
        """
        q0 = np.asarray(quat0, dtype=float)
        p0 = np.asarray(position0, dtype=float)
        w0 = np.asarray(omega0, dtype=float)
        if w0.shape != (3,) or not np.all(np.isfinite(w0)):
            raise ValueError(f"omega0 must be a finite (3,) vector, got {omega0!r}")
        if q0.shape != (4,) or not np.all(np.isfinite(q0)) or np.linalg.norm(q0) < 1e-9:
            raise ValueError(f"quat0 must be a finite non-zero (4,) quaternion, got {quat0!r}")
        if p0.shape != (2,) or not np.all(np.isfinite(p0)):
            raise ValueError(f"position0 must be a finite (2,) vector, got {position0!r}")
        c, spec = self.cfg, self.imu
        ekf = self.ekf
        ekf.nominal[:] = 0.0
        ekf.nominal[0:4] = quat_normalize(q0)
        ekf.nominal[4:7] = quat_to_matrix(ekf.nominal[0:4]).T @ w0
        ekf.nominal[16:18] = p0
        ekf.x = np.zeros((ekf.dim_x, 1))
        std = np.concatenate([
            [c.initial_tilt_std, c.initial_tilt_std, c.initial_yaw_std],
            np.full(3, c.initial_omega_std), np.full(3, c.initial_alpha_std),
            np.full(3, max(spec.gyro_bias_initial, 1e-9)),
            np.full(3, max(spec.accel_bias_initial, 1e-9)),
            np.full(2, c.initial_position_std)])
        ekf.P[:, :] = np.diag(std**2)
        self.t = 0.0
        self.q = np.zeros(2)
        self.dq = np.zeros(2)
        self._since_imu = 0.0
        self._since_enc = 0.0
        self._imu_this_period = True
        self._last_imu_t = -math.inf
        self._last_enc_t = -math.inf
        self._gyro_gated_run = 0
        self.reacquired = False     # the last IMU frame's gyro was re-acquired
        self.fault_reason: str | None = None
        self.counts = dict.fromkeys(
            ("imu_frames", "missed_periods", "rejected_nonfinite", "rejected_saturated",
             "rejected_gate_gyro", "rejected_gate_accel", "rejected_gate_mag",
             "rejected_encoders", "gyro_reacquired"), 0)

    # -- per period ------------------------------------------------------------------
    def predict(self, dt: float | None = None) -> None:
        """Propagate by ``dt`` [s] (default: the nominal period). Call once per period.

        ``dt = 0`` (two ticks at the same time) changes nothing; negative or non-finite
        ``dt`` raises ``ValueError``.
        """
        dt = self.dt if dt is None else float(dt)
        if not (dt >= 0.0 and math.isfinite(dt)):
            raise ValueError(f"predict: dt must be >= 0 and finite, got {dt!r}")
        if dt == 0.0:
            return
        if not self._imu_this_period:
            self.counts["missed_periods"] += 1
        self._imu_this_period = False
        self.ekf.predict(dt)
        self.t += dt
        self._since_imu += dt
        self._since_enc += dt
        self._check_health()

    def predict_update_imu(self, dt: float, gyro: np.ndarray | Sequence[float],
                           accel: np.ndarray | Sequence[float], t: float) -> bool:
        """:meth:`predict` ``(dt)`` then :meth:`update_imu` ``(gyro, accel, t)``, the same
        steps in the same order, with the filter's three kernels in one compiled call
        (``kernels.period_kernel``); returns what ``update_imu`` returns.
        """
        dt = float(dt)
        if not (dt > 0.0 and math.isfinite(dt)):
            self.predict(dt)
            return self.update_imu(gyro, accel, t)
        g = _vec3(gyro)
        a = _vec3(accel)
        valid = g is not None and a is not None and math.isfinite(t)
        fuse = valid and t > self._last_imu_t
        # predict()'s bookkeeping
        counts = self.counts
        if not self._imu_this_period:
            counts["missed_periods"] += 1
        self.t += dt
        self._since_imu += dt
        self._since_enc += dt
        check = self.fault_reason is None
        stale = self._since_imu > self.cfg.stale_imu_s
        ekf = self.ekf
        code, st = period_kernel(
            ekf.nominal, ekf.P, dt, ekf.R_shell, ekf.jerk_psd, ekf.gyro_rw_psd,
            ekf.accel_rw_psd, ekf.F, check, self._max_tilt_var if stale else math.inf,
            self._max_omega_var if stale else math.inf, fuse, g if fuse else self._gyro_b,
            a if fuse else self._accel_b, self._mount, self._sat_g, self._sat_a, ekf.gyro_var,
            ekf.accel_var, ekf.gate, ekf.lever_arm, ekf.g, ekf._H3, ekf._S3, ekf.d2)
        if check:
            if code == 1:
                self.fault_reason = "estimator_nonfinite"
            elif code == 2:
                self.fault_reason = "estimator_covariance"
        # update_imu()'s
        self._imu_this_period = True
        if not valid:
            counts["rejected_nonfinite"] += 1
            return False
        if not fuse:
            return False
        return self._imu_status(st, t, g)

    def update_imu(self, gyro: np.ndarray | Sequence[float], accel: np.ndarray | Sequence[float],
                   t: float, mag: np.ndarray | Sequence[float] | None = None) -> bool:
        """Fuse one IMU frame: sensor-frame gyro [rad/s], accel [m/s^2], optional mag [uT].

        ``t`` is the frame's timestamp [s]; a frame not newer than the last one is
        dropped. Returns True if at least one of its measurements was accepted.
        """
        self._imu_this_period = True
        g = _vec3(gyro)
        a = _vec3(accel)
        if g is None or a is None or not math.isfinite(t):
            self.counts["rejected_nonfinite"] += 1
            return False
        if t <= self._last_imu_t:
            return False
        st = self.ekf.update_imu_frame(g, a, self._mount, self._sat_g, self._sat_a)
        return self._imu_status(st, t, g, mag)

    def _imu_status(self, st: int, t: float, gyro: np.ndarray,
                    mag: np.ndarray | Sequence[float] | None = None) -> bool:
        # the counters and the gating fault of an IMU frame the filter has taken (status
        # bits ``st`` of ``kernels.imu_frame_kernel``; ``gyro`` its sensor-frame reading),
        # the gyro's re-acquisition, then the optional magnetometer
        counts = self.counts
        self.reacquired = False
        if st == _ST_BOTH_ACCEPTED and mag is None:
            # the usual frame, both measurements taken: the steps below that it reaches
            self._last_imu_t = t
            counts["imu_frames"] += 1
            self._gyro_gated_run = 0
            self._since_imu = 0.0
            if self.cfg.gate_fault_count <= 0 and self.fault_reason is None:
                self.fault_reason = "estimator_gating"
            return True
        if st & ST_NONFINITE:
            counts["rejected_nonfinite"] += 1
            return False
        self._last_imu_t = t
        counts["imu_frames"] += 1
        if st & (ST_GYRO_SATURATED | ST_ACCEL_SATURATED):
            counts["rejected_saturated"] += 1
        if st & ST_GYRO_ACCEPTED:
            self._gyro_gated_run = 0
        elif st & ST_GYRO_GATED:
            self._gyro_gated_run += 1
            if self._gyro_gated_run == self.cfg.gyro_reacquire_after and self.reacquire_gyro(
                    gyro):
                counts["gyro_reacquired"] += 1
                self._gyro_gated_run = 0
                self.reacquired = True
                st |= ST_GYRO_ACCEPTED
            else:
                counts["rejected_gate_gyro"] += 1
        if st & ST_ACCEL_GATED:
            counts["rejected_gate_accel"] += 1
        accepted = bool(st & (ST_GYRO_ACCEPTED | ST_ACCEL_ACCEPTED))
        if mag is not None and self.imu.magnetometer:
            accepted = self._update_mag(mag) or accepted
        if accepted:
            self._since_imu = 0.0
        if self._gyro_gated_run >= self.cfg.gate_fault_count and self.fault_reason is None:
            self.fault_reason = "estimator_gating"
        return accepted

    def reacquire_gyro(self, gyro: np.ndarray) -> bool:
        """Open the rate covariances and retry the gyro update of a sensor-frame reading
        (``reacquire.gyro_reacquire_kernel``); True if it now passes the gate."""
        ekf = self.ekf
        return bool(gyro_reacquire_kernel(ekf.nominal, ekf.P, self._mount @ gyro, ekf.gyro_var,
                                          ekf.gate, self._reacq_omega_var,
                                          self._reacq_alpha_var, ekf._H3, ekf._S3, ekf.d2))

    def _update_mag(self, mag: Sequence[float]) -> bool:
        m = np.asarray(mag, dtype=float)
        if m.shape != (3,) or not np.all(np.isfinite(m)):
            self.counts["rejected_nonfinite"] += 1
            return False
        np.dot(self._mount, m, out=self._mag_b)
        if self.ekf.update_mag(self._mag_b):
            return True
        self.counts["rejected_gate_mag"] += 1
        return False

    def update_encoders(self, q: Sequence[float], dq: Sequence[float], t: float) -> bool:
        """Take one encoder frame: pendulum angles q (2,) [rad] and rates dq (2,) [rad/s].

        Under the project's convention (MODEL.md §3) they are reported in the model's
        coordinates, so they carry no information on the shell attitude: they are
        checked and passed through to the estimate.
        """
        counts = self.counts
        if (type(q) is np.ndarray and type(dq) is np.ndarray and q.dtype is _F64
                and dq.dtype is _F64):
            # the core's own float64 buffers: no conversion (the values are the same)
            qa, da = q, dq
        else:
            qa = np.asarray(q, dtype=float)
            da = np.asarray(dq, dtype=float)
        # scalar checks on the two elements: numpy's reductions cost microseconds on
        # arrays this small; the checks and their order are those of the array form
        if qa.shape != (2,) or da.shape != (2,) or not math.isfinite(t):
            counts["rejected_encoders"] += 1
            return False
        q0, q1 = qa.tolist()
        d0, d1 = da.tolist()
        isfinite = math.isfinite
        if (not (isfinite(q0) and isfinite(q1) and isfinite(d0) and isfinite(d1))
                or max(abs(d0), abs(d1)) >= self.encoders.rate_range
                or t <= self._last_enc_t):
            counts["rejected_encoders"] += 1
            return False
        self._last_enc_t = t
        # element stores of the same doubles: a slice copy costs more for two elements
        sq, sdq = self.q, self.dq
        sq[0] = q0
        sq[1] = q1
        sdq[0] = d0
        sdq[1] = d1
        self._since_enc = 0.0
        return True

    # -- health and output -------------------------------------------------------------
    def _check_health(self) -> None:
        if self.fault_reason is not None:
            return
        # The covariance bounds judge growth without data (a dropout); a large initial
        # covariance that the IMU is shrinking is not a fault.
        stale = self._since_imu > self.cfg.stale_imu_s
        code = health_kernel(self.ekf.nominal, self.ekf.P,
                             self._max_tilt_var if stale else math.inf,
                             self._max_omega_var if stale else math.inf)
        if code == 1:
            self.fault_reason = "estimator_nonfinite"
        elif code == 2:
            self.fault_reason = "estimator_covariance"

    def health(self) -> Health:
        """Current health flags and counters."""
        cfg = self.cfg
        reason = self.fault_reason
        fields = {
            "ok": reason is None, "fault_reason": reason,
            "imu_stale": self._since_imu > cfg.stale_imu_s,
            "encoders_stale": self._since_enc > cfg.stale_encoders_s,
            "yaw_drift": self.ekf.P.item(2, 2) > cfg.max_yaw_std**2}
        fields.update(self.counts)
        return build_frozen(Health, fields)

    def estimate(self) -> Estimate:
        """Snapshot of the state, its covariance and the health (copies)."""
        ekf = self.ekf
        n = ekf.nominal
        P = ekf.P
        quat = n[0:4].copy()
        Rm = quat_to_matrix(quat)
        chart3 = matrix_to_chart(Rm)    # quat_to_chart(quat) without a second matrix
        Mt = self._mount_T
        cov = np.empty_like(P)
        world_cov(n, P, cov)
        position = n[16:18].copy()
        p00, p11, p22 = P.item(0, 0), P.item(1, 1), P.item(2, 2)
        # same fields, same order and same arithmetic as Estimate(...); the frozen
        # dataclass' generated __init__ costs a few microseconds per period
        return build_frozen(Estimate, {
            "t": self.t, "quat": quat, "omega": Rm @ n[4:7], "alpha": Rm @ n[7:10],
            "position": position, "chart": np.concatenate((position, chart3)),
            "chart_margin": float(chart_margin(chart3.item(1))),
            "q": self.q.copy(), "dq": self.dq.copy(),
            "gyro_bias": Mt @ n[10:13], "accel_bias": Mt @ n[13:16], "cov": cov,
            "tilt_std": math.sqrt(max(p00 + p11, 0.0)),
            "yaw_std": math.sqrt(max(p22, 0.0)), "health": self.health()})

    def measured_state(self, out: np.ndarray) -> str | None:
        """The law's measured state, what the controller takes of :meth:`estimate` each
        period: ``out`` (12,) <- chart x (5,) of eq. (1), world omega (3,), q (2), dq (2),
        the same values bit for bit as ``estimate().chart``, ``.omega``, ``.q``, ``.dq``.

        Returns the latched fault reason, ``out`` untouched, or None (healthy). Why: the
        snapshot's covariance, biases and health record cost most of a control period's
        estimator time, and the law uses none of them.
        """
        reason = self.fault_reason
        if reason is not None:
            return reason
        measured_state_kernel(self.ekf.nominal, self.q, self.dq, out)
        return None

    @property
    def rolling_radius(self) -> float:
        """Effective rolling radius of the dead reckoning and accelerometer model [m]."""
        return self.ekf.R_shell

    @rolling_radius.setter
    def rolling_radius(self, value: float) -> None:
        value = float(value)
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"rolling_radius must be a positive finite length, got {value!r}")
        self.ekf.R_shell = value

    @property
    def blocks(self) -> dict[str, slice]:
        """Index ranges of the error-state blocks in ``Estimate.cov``."""
        return dict(SLICE)
