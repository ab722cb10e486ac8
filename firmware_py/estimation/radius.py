"""Online estimate of the shell's rolling radius from the IMU (a small Kalman filter).

Why a separate, slow estimator and not an EKF state: the accelerometer sees the radius
only through the centre acceleration ``R_s (alpha x e_z)``; as an EKF state its regressor
is the EKF's own angular acceleration, whose noise biases the estimate low (errors in
variables), and the EKF's tilt (and accelerometer bias) absorbs a radius error.  Here
the regressor is built from the gyro alone and both sides of the regression go through
the same band-pass filter, in the world frame, where the nuisances are slow.

Measurement (world frame, horizontal components).  ``R`` is the estimator's own attitude
(below), ``M`` the mount (sensor -> body), ``b_g``, ``b_a`` the shell estimator's biases
(sensor frame) smoothed over ``bias_tau_s``, ``p`` the lever arm (body):

    omega_b = M (gyro - b_g),   f_w = R M (accel - b_a),   p_w = R p
    alpha_w = R (d/dt omega_b)                       (first difference of the gyro)
    z = [f_w - alpha_w x p_w - omega_w x (omega_w x p_w)]_xy = R_s x + nuisance + noise
    x = [alpha_w x e_z]_xy = (alpha_wy, -alpha_wx)

(the rolling-without-slip centre acceleration, the accelerometer equation of
``kernels.py`` rotated to the world).  The difference quotient belongs to the midpoint of
two samples, so ``f_w``, ``omega_w``, ``p_w`` and ``R`` enter as two-sample means.

Own attitude: ``R`` is propagated with the bias-corrected gyro and pulled towards the
shell estimator's attitude with the time constant ``attitude_tau_s``.  The shell
estimator's attitude (and its bias states) absorb part of a radius mismatch at the
regressor's frequencies; the slow pull keeps that out of ``R`` and ``b``, so the
estimate is not dragged towards the radius the shell estimator is using.

Band-pass ``G`` (high-pass ``hp_hz``, low-pass ``lp_hz``, Butterworth biquads, bilinear
with prewarping) on ``z`` and ``x`` alike:

* the term that competes is ``g [tilt error]``: a gyro-bias error along the body's mean
  rotation axis makes a world tilt error that turns with the heading, exactly like the
  centripetal term of a steady circle, so at the circle's own frequency the radius is
  confounded with the gyro bias.  Tilt errors are slow in the world frame and the
  high-pass removes them; the radius is identified from the faster angular
  accelerations (floor bumps, control action) only;
* the low-pass bounds the differentiated gyro noise in ``x``;
* the same linear filter on both sides keeps ``z = R_s x`` exact (same phase and gain).

Excitation gate.  Gyro noise ``n`` biases the regression twice: errors in variables
(``-R_s var(G s n) / E[x_f^2]``) and through the attitude, which integrates the same
noise (``g [tilt]`` and ``x`` then share ``n``: about ``2 g sigma_g^2 sum(h^2) / E[x_f^2]``).
Both are ``noise_bias_coeff / E[x_f^2]``; the filter updates only while the running mean
``E[x_f^2]`` (over ``var_tau_s``) keeps that below ``max_noise_bias``.  Without in-band
excitation (a steady circle) the estimate therefore stays at its prior, with its prior
standard deviation, instead of drifting (measured: on the steady kinematic circle an
ungated filter drifted from 0.21 to 0.13 m in 40 s).

Remaining bias (measured, benchmarks/radius_online.py): with floor bumps the shell's
attitude oscillates by ``phi = -alpha / omega^2``, which turns any vertical specific-force
error ``e`` (accelerometer bias along the vertical, attitude error times ``g``) into a
horizontal ``e phi`` in phase with ``alpha``: a radius error ``-e / omega^2`` (0.05 s^2
at 4.4 rad/s: 0.02 m/s^2 of vertical error is 1 mm).  The shell estimator's early
attitude and bias errors (25 mrad and 0.05 m/s^2 in the first second) bias the first
seconds' estimate by several percent; it decays as they converge.  The options
``estimate_accel_bias`` / ``estimate_attitude_error`` add these as nuisance parameters
(3 each, regressors through the same ``G``); they did not improve the closed loop and are
off by default.

Kalman filter on ``theta = (R_s[, bias residual][, attitude error])``, ``R_s`` a random
walk of density ``q_psd`` [m^2/s], one scalar update per horizontal axis and sample:

    S = h P h^T + r,   K = P h^T / S,   theta += K (z_f - h theta),   P -= K h P

The band-passed residual is coloured, so its per-sample variance ``v`` (exponential mean
over ``var_tau_s``) is turned into the white-noise equivalent ``r = v / sum(h_k^2)``
(``h_k`` the impulse response of ``G``): a white input of per-sample variance ``r`` gives
``v`` at the filter's output.  Where ``v`` is dominated by slow leakage rather than white
noise this makes the reported standard deviation conservative (measured: actual error
0.3 to 0.6 of it in the first 20 s, about 1.0 at 40 to 60 s).  A residual beyond ``gate``
standard deviations is skipped, so a gross radius error is gated rather than learnt
(measured on kinematic data: true radii 10 % to 50 % above the prior are learnt; ten
times the prior stalled the estimate at 1.05 times the prior).  The radius is clamped to
``[min_scale, max_scale] radius0``.

Fed back (``ShellEstimator.rolling_radius = radius``), the shell estimator's tilt stops
absorbing the mismatch.  One :meth:`update` call is one IMU sample; the per-sample work
is one compiled kernel (``_radius_kernel``, firmware_py/estimation/radius_kernels.py), no
allocation.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from firmware_py.estimation.radius_kernels import (
    _N_STATE,
    _NX,
    _P,
    _Q0,
    _THETA,
    _V,
    _XPOW,
    ST_GATED,
    ST_LOW_EXCITATION,
    ST_REJECTED,
    ST_UPDATED,
    ST_WARMUP,
    _butter2,
    _impulse_energy,
    _radius_kernel,
)

__all__ = ["RollingRadiusEstimator", "ST_REJECTED", "ST_WARMUP", "ST_UPDATED", "ST_GATED",
           "ST_LOW_EXCITATION"]


class RollingRadiusEstimator:
    """Slow Kalman filter on the rolling radius from gyro, accelerometer and the shell
    estimator's attitude and biases (module docstring).

    Parameters
    ----------
    radius0 : prior radius [m] (the design radius); prior_std : its standard deviation
        [m] (default 10 % of ``radius0``).
    dt : IMU sample period [s]; lever_arm : (3,) IMU position from the centre, body [m];
    mount : (3, 3) sensor -> body rotation (identity if None).
    hp_hz, lp_hz, hp_order, lp_order : band-pass corners [Hz] and orders (2 or 4).
    q_psd : radius random-walk density [m^2/s].
    var_tau_s : averaging time of the residual variance and the excitation [s];
    noise0 : initial per-sample residual std [m/s^2]; warmup_s : filter settling before
    updates [s]; gate : residual gate [standard deviations].
    attitude_tau_s : pull of the own attitude towards the shell estimator's [s].
    gyro_noise_std : per-sample gyro noise [rad/s] (``ImuSpec.gyro_sample_std``);
    max_noise_bias : excitation gate, the admitted gyro-noise bias [m]; g [m/s^2].
    estimate_accel_bias, accel_bias_std, accel_bias_psd : optional residual
    accelerometer bias parameters (sensor frame) [m/s^2, (m/s^2)^2/s].
    bias_tau_s : smoothing of the shell estimator's biases [s].
    estimate_attitude_error, attitude_error_std, attitude_error_psd : optional body-frame
    attitude error parameters [rad, rad^2/s].
    min_scale, max_scale : output clamp as fractions of ``radius0``.
    """

    def __init__(self, radius0: float, dt: float, lever_arm: Sequence[float],
                 mount: np.ndarray | None = None, prior_std: float | None = None,
                 hp_hz: float = 0.3, lp_hz: float = 2.5, hp_order: int = 2, lp_order: int = 4,
                 q_psd: float = 1e-9,
                 var_tau_s: float = 2.0, noise0: float = 5e-3, warmup_s: float = 1.0,
                 gate: float = 5.0, attitude_tau_s: float = 5.0,
                 gyro_noise_std: float = 5.5e-3, max_noise_bias: float = 2e-4,
                 g: float = 9.81, estimate_accel_bias: bool = False,
                 accel_bias_std: float = 0.03, accel_bias_psd: float = 1e-4,
                 bias_tau_s: float = 1.0, estimate_attitude_error: bool = False,
                 attitude_error_std: float = 0.01, attitude_error_psd: float = 1e-5,
                 min_scale: float = 0.5, max_scale: float = 2.0) -> None:
        radius0 = float(radius0)
        dt = float(dt)
        if not (math.isfinite(radius0) and radius0 > 0.0):
            raise ValueError(f"radius0 must be a positive finite length, got {radius0!r}")
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be a positive finite period, got {dt!r}")
        fs = 1.0 / dt
        if not (0.0 < hp_hz < lp_hz < 0.45 * fs):
            raise ValueError(f"need 0 < hp_hz < lp_hz < 0.45 fs, got {hp_hz!r}, {lp_hz!r}")
        hp_order, lp_order = int(hp_order), int(lp_order)
        if hp_order not in (2, 4) or lp_order not in (2, 4):
            raise ValueError(f"filter orders must be 2 or 4, got {hp_order!r}, {lp_order!r}")
        if not (0.0 < min_scale <= 1.0 <= max_scale):
            raise ValueError("need 0 < min_scale <= 1 <= max_scale")
        for name, val in (("q_psd", q_psd), ("var_tau_s", var_tau_s), ("noise0", noise0),
                          ("warmup_s", warmup_s), ("gate", gate),
                          ("gyro_noise_std", gyro_noise_std),
                          ("g", g), ("accel_bias_std", accel_bias_std),
                          ("accel_bias_psd", accel_bias_psd),
                          ("attitude_error_std", attitude_error_std),
                          ("attitude_error_psd", attitude_error_psd)):
            if not (math.isfinite(val) and val >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {val!r}")
        if not (math.isfinite(max_noise_bias) and max_noise_bias > 0.0):
            raise ValueError(f"max_noise_bias must be positive, got {max_noise_bias!r}")
        for name, val in (("attitude_tau_s", attitude_tau_s), ("bias_tau_s", bias_tau_s)):
            if not (math.isfinite(val) and val > 0.0):
                raise ValueError(f"{name} must be positive, got {val!r}")
        self.radius0 = radius0
        self.prior_std = 0.1 * radius0 if prior_std is None else float(prior_std)
        if not (math.isfinite(self.prior_std) and self.prior_std > 0.0):
            raise ValueError(f"prior_std must be positive, got {prior_std!r}")
        self.dt = dt
        self.noise0 = float(noise0)
        self.accel_bias_std = float(accel_bias_std)
        self.attitude_error_std = float(attitude_error_std)
        self._n_bias = 3 if estimate_accel_bias else 0
        self._lever = np.ascontiguousarray(lever_arm, dtype=float)
        if self._lever.shape != (3,):
            raise ValueError("lever_arm must be a (3,) vector")
        self._mount = np.ascontiguousarray(np.eye(3) if mount is None else mount, dtype=float)
        if self._mount.shape != (3, 3):
            raise ValueError("mount must be a (3, 3) rotation")
        hp = _butter2(hp_hz, fs, highpass=True)
        lp = _butter2(lp_hz, fs, highpass=False)
        # impulse response long enough for the high-pass pole to decay (~e^-20)
        n_imp = int(20.0 / (2.0 * math.pi * hp_hz * dt)) + 16
        stages = [hp] * (hp_order // 2) + [lp] * (lp_order // 2)
        self.kappa = 1.0 / _impulse_energy(stages, n_imp)
        # band-passed regressor noise from white gyro noise, both axes [(rad/s^2)^2], and
        # the two noise biases it causes (module docstring, "Excitation")
        self.regressor_noise_var = 2.0 * gyro_noise_std**2 * _impulse_energy(stages, n_imp, dt)
        self.noise_bias_coeff = (radius0 * self.regressor_noise_var
                                 + 2.0 * g * gyro_noise_std**2 / self.kappa)
        self.min_excitation = self.noise_bias_coeff / max_noise_bias
        self._par = np.array([
            dt, min_scale * radius0, max_scale * radius0, q_psd, self.kappa,
            1.0 - math.exp(-0.5 * dt / max(var_tau_s, dt)), gate * gate,
            max(1.0, round(warmup_s / dt)), 1.0 / attitude_tau_s, self.min_excitation,
            hp_order // 2, lp_order // 2, 3 if estimate_accel_bias else 0, accel_bias_psd,
            1.0 - math.exp(-dt / bias_tau_s), 3 if estimate_attitude_error else 0,
            attitude_error_psd,
            *hp, *lp])
        self._st = np.zeros(_N_STATE)
        self._zero3 = np.zeros(3)
        self._Rm = np.zeros((3, 3))
        self._Rn = np.zeros((3, 3))
        self._work = np.zeros(3 * _NX)
        self.reset()

    def reset(self, radius0: float | None = None) -> None:
        """Back to the prior (``radius0`` or the constructor's), filters at rest."""
        r0 = self.radius0 if radius0 is None else float(radius0)
        if not (math.isfinite(r0) and r0 > 0.0):
            raise ValueError(f"radius0 must be a positive finite length, got {r0!r}")
        self._st[:] = 0.0
        self._st[_THETA] = r0
        self._st[_P] = self.prior_std**2
        for j in range(1, _NX):
            std = self.accel_bias_std if j <= self._n_bias else self.attitude_error_std
            self._st[_P + (_NX + 1) * j] = std**2
        self._st[_V] = self.noise0**2
        self.counts = {"samples": 0, "rejected": 0, "gated": 0, "low_excitation": 0}

    def update(self, gyro: np.ndarray, accel: np.ndarray, quat: np.ndarray,
               gyro_bias: np.ndarray | None = None,
               accel_bias: np.ndarray | None = None) -> int:
        """One IMU sample: sensor-frame gyro [rad/s] and accel [m/s^2], attitude ``quat``
        (w, x, y, z) body -> world and sensor-frame biases from the shell estimator.

        Returns an ``ST_*`` code; a non-finite input changes nothing (``ST_REJECTED``).
        """
        z3 = self._zero3
        st = _radius_kernel(self._st, self._par, np.asarray(quat, dtype=float), self._mount,
                            self._lever, np.asarray(gyro, dtype=float),
                            np.asarray(accel, dtype=float),
                            z3 if gyro_bias is None else np.asarray(gyro_bias, dtype=float),
                            z3 if accel_bias is None else np.asarray(accel_bias, dtype=float),
                            self._Rm, self._Rn, self._work)
        c = self.counts
        if st == ST_REJECTED:
            c["rejected"] += 1
        else:
            c["samples"] += 1
            if st == ST_GATED:
                c["gated"] += 1
            elif st == ST_LOW_EXCITATION:
                c["low_excitation"] += 1
        return st

    @property
    def radius(self) -> float:
        """Current radius estimate [m]."""
        return float(self._st[_THETA])

    @property
    def std(self) -> float:
        """Its standard deviation [m] (from the white-noise-equivalent model)."""
        return math.sqrt(max(float(self._st[_P]), 0.0))

    @property
    def excitation(self) -> float:
        """Mean power of the band-passed regressor, both axes [(rad/s^2)^2]."""
        return float(self._st[_XPOW])

    @property
    def attitude(self) -> np.ndarray:
        """The estimator's own attitude quaternion (w, x, y, z) body -> world."""
        return self._st[_Q0:_Q0 + 4].copy()
