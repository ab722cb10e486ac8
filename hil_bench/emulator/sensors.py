"""Measurement models of the shell IMU and the pendulum encoders (pure, seeded).

The accelerometer of a rolling shell does not measure gravity alone.  The shell
centre moves with ``v_c = omega x r`` (``r = (0, 0, R)`` from the contact point to
the centre, rolling without slip on the plane), so ``a_c = omega' x r``; a point at
``p = R(q) lever_arm`` from the centre adds ``omega' x p + omega x (omega x p)``.  The
sensor measures the specific force ``f = a - g_vec`` with ``g_vec = (0, 0, -g)``:

    f_world = a_c + alpha x p + omega x (omega x p) + (0, 0, g)
    accel   = C^T f_world + b_a + n_a,     gyro = C^T omega + b_g + n_g

where ``C = R(q) M`` maps sensor to world (``M`` = the mount rotation, sensor ->
body).  Biases follow a random walk from a turn-on value, noise is white, readings
are quantised and clipped at full scale, all from :class:`ImuSpec` with the density
convention of ``firmware_py.config.sensors``.  One ``measure`` call is one output
sample (the bias walks one period per call).  :meth:`ImuModel.measure` evaluates all of
this in one compiled scalar kernel (:func:`_imu_kernel`) on one batch of normal draws per
sample, taken from the seeded generator in the order bias walks (gyro, accel), white
noise (gyro, accel, mag): the same stream as one draw of 3 per term.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from firmware_py.config.sensors import EncoderSpec, ImuSpec

__all__ = [
    "ImuSample",
    "ImuModel",
    "EncoderModel",
    "NormalBlocks",
    "quat_matrix",
    "specific_force_world",
    "ideal_imu",
]


def quat_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of the unit quaternion ``q = (w, x, y, z)`` (normalised here)."""
    w, x, y, z = np.asarray(q, dtype=float) / math.sqrt(float(np.dot(q, q)))
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def specific_force_world(
    Rwb: np.ndarray, omega: np.ndarray, alpha: np.ndarray, lever_arm: np.ndarray,
    R: float, g: float, centre_accel: np.ndarray | None = None,
) -> np.ndarray:
    """Specific force at the IMU in the world frame [m/s^2] (module docstring).

    Rwb (3, 3) body -> world; omega, alpha (3,) world [rad/s, rad/s^2]; lever_arm (3,)
    body [m]; centre_accel (3,) overrides the rolling value ``alpha x (0, 0, R)``.
    """
    p = Rwb @ lever_arm
    if centre_accel is None:
        a_c = np.array([alpha[1] * R, -alpha[0] * R, 0.0])
    else:
        a_c = np.asarray(centre_accel, dtype=float)
    f = a_c + np.cross(alpha, p) + np.cross(omega, np.cross(omega, p))
    f[2] += g
    return f


def ideal_imu(
    spec: ImuSpec, quat: np.ndarray, omega: np.ndarray, alpha: np.ndarray, R: float, g: float,
    centre_accel: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Noise-free (gyro, accel, mag) in the sensor frame: rad/s, m/s^2, uT."""
    Rwb = quat_matrix(np.asarray(quat, dtype=float))
    C = Rwb @ quat_matrix(np.asarray(spec.mount_quat, dtype=float))
    f = specific_force_world(Rwb, np.asarray(omega, dtype=float), np.asarray(alpha, dtype=float),
                             np.asarray(spec.lever_arm, dtype=float), R, g, centre_accel)
    return C.T @ omega, C.T @ f, C.T @ np.asarray(spec.mag_field, dtype=float)


class NormalBlocks:
    """Standard normal draws of a seeded generator, ``n`` per sample, taken from it
    ``block`` samples at a time.

    NumPy's ``Generator.standard_normal(k)`` fills its output one draw after the other
    from the generator's stream, so sample ``i`` of a block holds exactly the draws
    ``standard_normal(n)`` would have returned on the ``i``-th call: the readings are
    the same bits, one generator call per block instead of one per sample (the
    generator itself runs ahead by up to a block).
    """

    def __init__(self, rng: np.random.Generator, n: int, block: int = 256) -> None:
        self.rng = rng
        self.n = n
        self.block = block
        self.buf = np.empty(0)
        self.pos = 0

    def take(self) -> np.ndarray:
        """The next sample's ``n`` draws (a view of the block)."""
        pos = self.pos
        if pos >= self.buf.shape[0]:
            self.buf = self.rng.standard_normal(self.n * self.block)
            pos = 0
        self.pos = pos + self.n
        return self.buf[pos:pos + self.n]


@dataclass(frozen=True)
class ImuSample:
    """One IMU output sample, sensor frame. ``mag`` is None without a magnetometer."""

    gyro: np.ndarray
    accel: np.ndarray
    mag: np.ndarray | None
    saturated: bool


class ImuModel:
    """Seeded IMU: true state in, :class:`ImuSample` out (module docstring).

    ``noise=False`` gives the ideal sensor (no bias, no noise) but still quantises and
    clips, so the full-scale behaviour is the same.
    """

    def __init__(self, spec: ImuSpec, R: float, g: float, seed: int | None = 0,
                 noise: bool = True) -> None:
        self.spec = spec
        self.R = float(R)
        self.g = float(g)
        self.noise = noise
        self._rng = np.random.default_rng(seed)
        # mount rotation (3, 3), lever arm (3,) and field (3,) side by side in one array,
        # for a compiled caller (hil_bench.emulator.frame_values): one argument
        self._geom = np.empty(15)
        self._geom[0:9] = quat_matrix(np.asarray(spec.mount_quat, dtype=float)).ravel()
        self._geom[9:12] = np.asarray(spec.lever_arm, dtype=float)
        self._geom[12:15] = np.asarray(spec.mag_field, dtype=float)
        self._mount = self._geom[0:9].reshape(3, 3)
        self._lever = self._geom[9:12]
        self._mag_w = self._geom[12:15]
        self._sg = spec.gyro_noise_density * math.sqrt(spec.rate_hz)
        self._sa = spec.accel_noise_density * math.sqrt(spec.rate_hz)
        self._wg = spec.gyro_bias_random_walk * math.sqrt(spec.dt)
        self._wa = spec.accel_bias_random_walk * math.sqrt(spec.dt)
        # the biases, walked in place by the kernel: gyro_bias and accel_bias are views
        self._bias = np.zeros(6)
        self.gyro_bias = self._bias[0:3]
        self.accel_bias = self._bias[3:6]
        if noise:
            self.gyro_bias[:] = self._rng.normal(0.0, spec.gyro_bias_initial, 3)
            self.accel_bias[:] = self._rng.normal(0.0, spec.accel_bias_initial, 3)
        self._has_mag = bool(spec.magnetometer)
        self._n_draws = 15 if self._has_mag else 12
        self._z = NormalBlocks(self._rng, self._n_draws)
        self._no_draws = np.zeros(15)
        self._zero3 = np.zeros(3)
        self._par = np.array([self.R, self.g, self._wg, self._wa, self._sg, self._sa,
                              spec.mag_noise_std, spec.gyro_lsb, spec.accel_lsb,
                              spec.gyro_range, spec.accel_range], dtype=float)
        #: the compiled sample's arguments (:func:`hil_bench.emulator.frame_values.imu_values`):
        #: mount and lever geometry (15,), parameters (11,), magnetometer on, biases (6,)
        self.geom, self.par, self.has_mag, self.bias = (self._geom, self._par, self._has_mag,
                                                        self._bias)
        #: the draws of a sample without noise (zeros, never written)
        self.no_draws = self._no_draws

    def draws(self) -> np.ndarray:
        """The normal draws of the next sample (zeros without noise)."""
        return self._z.take() if self.noise else self._no_draws

    def measure(self, quat: np.ndarray, omega: np.ndarray, alpha: np.ndarray,
                centre_accel: np.ndarray | None = None) -> ImuSample:
        """One output sample from the true quaternion (4,), world omega and alpha (3,)."""
        out = np.empty(9)
        saturated = self.measure_into(quat, omega, alpha, out, centre_accel)
        return ImuSample(gyro=out[0:3], accel=out[3:6],
                         mag=out[6:9] if self._has_mag else None, saturated=saturated)

    def measure_into(self, quat: np.ndarray, omega: np.ndarray, alpha: np.ndarray,
                     out: np.ndarray, centre_accel: np.ndarray | None = None) -> bool:
        """:meth:`measure` into ``out`` (9,) <- gyro, accel, mag (the same draws and
        values); returns the saturation flag. The emulator's per-sample path: no sample
        object is built."""
        z = self._z.take() if self.noise else self._no_draws
        if centre_accel is None:
            ca, use_ca = self._zero3, False
        else:
            ca, use_ca = np.asarray(centre_accel, dtype=float), True
        return _imu_kernel(np.asarray(quat, dtype=float), np.asarray(omega, dtype=float),
                           np.asarray(alpha, dtype=float), ca, use_ca, self._mount,
                           self._lever, self._mag_w, self._par, z, self.noise,
                           self._has_mag, self.gyro_bias, self.accel_bias, out)


@njit(cache=True, error_model="numpy")
def _imu_kernel(quat, omega, alpha, ca, use_ca, M, lever, mag_w, par, z, noise, has_mag,
                gb, ab, out):
    """The module docstring's sensor equations for one sample, in scalars.

    par = (R, g, w_g, w_a, s_g, s_a, s_mag, gyro_lsb, accel_lsb, gyro_range, accel_range);
    z (12,) or (15,) standard normal draws (unused without noise); gb, ab (3,) biases,
    walked in place; out (9,) <- gyro [rad/s], accel [m/s^2], mag [uT] in the sensor
    frame. Returns the saturation flag (any |reading| >= full scale before quantisation).
    """
    R, g = par[0], par[1]
    n = 1.0 / math.sqrt(quat[0] * quat[0] + quat[1] * quat[1] + quat[2] * quat[2]
                        + quat[3] * quat[3])
    w, x, y, zq = quat[0] * n, quat[1] * n, quat[2] * n, quat[3] * n
    Rwb = np.empty((3, 3))
    Rwb[0, 0] = 1 - 2 * (y * y + zq * zq)
    Rwb[0, 1] = 2 * (x * y - w * zq)
    Rwb[0, 2] = 2 * (x * zq + w * y)
    Rwb[1, 0] = 2 * (x * y + w * zq)
    Rwb[1, 1] = 1 - 2 * (x * x + zq * zq)
    Rwb[1, 2] = 2 * (y * zq - w * x)
    Rwb[2, 0] = 2 * (x * zq - w * y)
    Rwb[2, 1] = 2 * (y * zq + w * x)
    Rwb[2, 2] = 1 - 2 * (x * x + y * y)
    # lever arm in the world frame, p = R(q) lever_arm
    p0 = Rwb[0, 0] * lever[0] + Rwb[0, 1] * lever[1] + Rwb[0, 2] * lever[2]
    p1 = Rwb[1, 0] * lever[0] + Rwb[1, 1] * lever[1] + Rwb[1, 2] * lever[2]
    p2 = Rwb[2, 0] * lever[0] + Rwb[2, 1] * lever[1] + Rwb[2, 2] * lever[2]
    if use_ca:
        f0, f1, f2 = ca[0], ca[1], ca[2]
    else:
        f0, f1, f2 = alpha[1] * R, -alpha[0] * R, 0.0
    # omega x p, then alpha x p + omega x (omega x p)
    o0, o1, o2 = omega[0], omega[1], omega[2]
    a0, a1, a2 = alpha[0], alpha[1], alpha[2]
    c0 = o1 * p2 - o2 * p1
    c1 = o2 * p0 - o0 * p2
    c2 = o0 * p1 - o1 * p0
    f0 = f0 + (a1 * p2 - a2 * p1) + (o1 * c2 - o2 * c1)
    f1 = f1 + (a2 * p0 - a0 * p2) + (o2 * c0 - o0 * c2)
    f2 = f2 + (a0 * p1 - a1 * p0) + (o0 * c1 - o1 * c0) + g
    saturated = False
    for j in range(3):
        # column j of C = R(q) M (sensor -> world); C^T v is the sensor-frame reading
        k0 = Rwb[0, 0] * M[0, j] + Rwb[0, 1] * M[1, j] + Rwb[0, 2] * M[2, j]
        k1 = Rwb[1, 0] * M[0, j] + Rwb[1, 1] * M[1, j] + Rwb[1, 2] * M[2, j]
        k2 = Rwb[2, 0] * M[0, j] + Rwb[2, 1] * M[1, j] + Rwb[2, 2] * M[2, j]
        gyro = k0 * o0 + k1 * o1 + k2 * o2
        accel = k0 * f0 + k1 * f1 + k2 * f2
        mag = k0 * mag_w[0] + k1 * mag_w[1] + k2 * mag_w[2]
        if noise:
            gb[j] = gb[j] + par[2] * z[j]
            ab[j] = ab[j] + par[3] * z[3 + j]
            gyro = gyro + gb[j] + par[4] * z[6 + j]
            accel = accel + ab[j] + par[5] * z[9 + j]
            if has_mag:
                mag = mag + par[6] * z[12 + j]
        if abs(gyro) >= par[9] or abs(accel) >= par[10]:
            saturated = True
        out[j] = _quantise_clip(gyro, par[7], par[9])
        out[3 + j] = _quantise_clip(accel, par[8], par[10])
        out[6 + j] = mag
    return saturated


@njit(cache=True, error_model="numpy")
def _quantise_clip(v, lsb, full_scale):
    # round half to even (np.round), then clip; NaN passes through as np.clip does
    if lsb > 0.0:
        v = np.rint(v / lsb) * lsb
    if v < -full_scale:
        return -full_scale
    if v > full_scale:
        return full_scale
    return v


class EncoderModel:
    """Seeded pendulum encoders: angle quantised to counts, rate with white noise,
    clipped at ``rate_range``. Angles and rates in the model's coordinates (q1, q2)."""

    def __init__(self, spec: EncoderSpec, seed: int | None = 0, noise: bool = True) -> None:
        self.spec = spec
        self.noise = noise
        self._rng = np.random.default_rng(seed)
        self._z = NormalBlocks(self._rng, 2)
        self._no_draws = np.zeros(2)
        #: whether a sample draws rate noise
        self.noisy = noise and spec.rate_noise_std > 0.0
        #: the draws of a sample without noise (zeros, never written)
        self.no_draws = self._no_draws

    def draws(self) -> np.ndarray:
        """The normal draws of the next sample (zeros without rate noise)."""
        return self._z.take() if self.noisy else self._no_draws

    def measure(self, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(q, dq) (2,) true -> (q_meas, dq_meas) (2,) [rad, rad/s]."""
        q_m = np.empty(2)
        dq_m = np.empty(2)
        self.measure_into(q, dq, q_m, dq_m)
        return q_m, dq_m

    def measure_into(self, q: np.ndarray, dq: np.ndarray, q_out: np.ndarray,
                     dq_out: np.ndarray) -> None:
        """:meth:`measure` into ``q_out``, ``dq_out`` (2,) (the same draws and values)."""
        spec = self.spec
        noisy = self.noise and spec.rate_noise_std > 0.0
        z = self._z.take() if noisy else self._no_draws
        _encoder_kernel(np.asarray(q, dtype=float), np.asarray(dq, dtype=float), z, noisy,
                        spec.angle_lsb, spec.rate_noise_std, spec.rate_range, q_out, dq_out)


@njit(cache=True, error_model="numpy")
def _encoder_kernel(q, dq, z, noisy, lsb, sigma, rate_range, q_out, dq_out):
    """Encoder readings (:meth:`EncoderModel.measure`): the angle rounded (half to even) to
    whole counts of ``lsb``, the rate plus ``sigma z`` when noisy, clipped at
    ``rate_range`` (NaN passes through, as np.clip)."""
    for j in range(2):
        q_out[j] = np.rint(q[j] / lsb) * lsb
        r = dq[j] + sigma * z[j] if noisy else dq[j]
        if r < -rate_range:
            r = -rate_range
        elif r > rate_range:
            r = rate_range
        dq_out[j] = r
