"""Truth motions and a small simulation loop for the estimator tests."""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

from firmware_py.config.sensors import EncoderSpec, EstimatorParams, ImuSpec
from firmware_py.estimation import ShellEstimator
from firmware_py.estimation.calibration import ImuSample
from firmware_py.model.params import BallParams
from hil_bench.emulator.sensors import ImuModel, quat_matrix

BALL = BallParams(m=0.5, mp=1.0, R=0.2, l=0.15, g=9.8, Jpc=0.02)
C_RATE = math.pi / 10.0
Q0 = np.array([0.9238795325112867, 0.0, 0.3826834323650898, 0.0])  # 45 deg about y


def wxyz(rot: Rotation) -> np.ndarray:
    q = rot.as_quat()
    return np.concatenate([q[..., 3:4], q[..., 0:3]], axis=-1)


def rot(q: np.ndarray) -> Rotation:
    q = np.asarray(q)
    return Rotation.from_quat(np.concatenate([q[..., 1:4], q[..., 0:1]], axis=-1))


def circle(t: np.ndarray, R: float = BALL.R, q0: np.ndarray = Q0):
    """Closed-form rolling on the paper's circle reference, omega = Rz(-c t) e_x:
    R(t) = Rz(-c t) Exp(t (1, 0, c)) R0. Returns quat (N,4), omega, alpha (N,3), pos (N,2)."""
    ct = C_RATE * t
    r = (Rotation.from_rotvec(np.outer(-ct, [0, 0, 1.0]))
         * Rotation.from_rotvec(np.outer(t, [1.0, 0, C_RATE])) * rot(q0))
    omega = np.stack([np.cos(ct), -np.sin(ct), 0 * t], axis=1)
    alpha = C_RATE * np.stack([-np.sin(ct), -np.cos(ct), 0 * t], axis=1)
    pos = np.stack([R * (np.cos(ct) - 1) / C_RATE, -R * np.sin(ct) / C_RATE], axis=1)
    return wxyz(r), omega, alpha, pos


def run_circle(duration: float, seed: int, spec: ImuSpec | None = None,
               est: EstimatorParams | None = None, perturb: bool = True):
    """Run the estimator on emulator IMU data; returns (estimator, errors (M,17), P (M,17,17),
    tilt errors (N,)). Errors are taken every 0.5 s in the filter's error coordinates."""
    spec = spec or ImuSpec()
    dt = spec.dt
    t = np.arange(0.0, duration, dt)
    quat, omega, alpha, pos = circle(t)
    model = ImuModel(spec, R=BALL.R, g=BALL.g, seed=seed)
    e = ShellEstimator(spec, EncoderSpec(), BALL, est, dt=dt)
    rng = np.random.default_rng(seed + 1000)
    d0 = rng.multivariate_normal(np.zeros(17), e.ekf.P) if perturb else np.zeros(17)
    q_init = wxyz(Rotation.from_rotvec(-d0[0:3]) * rot(quat[0]))
    mount = quat_matrix(np.asarray(spec.mount_quat, float))
    errs, covs, tilt = [], [], np.empty(len(t))
    for k in range(len(t)):
        s = model.measure(quat[k], omega[k], alpha[k])
        if k == 0:
            e.reset(q_init, pos[0] - d0[15:17], quat_matrix(q_init) @ mount @ s.gyro)
        else:
            e.predict(dt)
        e.update_imu(s.gyro, s.accel, t[k])
        n = e.ekf.nominal
        Rt, Rh = quat_matrix(quat[k]), quat_matrix(n[0:4])
        tilt[k] = math.acos(min(1.0, float(Rt[2] @ Rh[2])))
        if (k + 1) % int(0.5 / dt) == 0:
            err = np.empty(17)
            err[0:3] = Rotation.from_matrix(Rt @ Rh.T).as_rotvec()
            err[3:6] = Rt.T @ omega[k] - n[4:7]
            err[6:9] = Rt.T @ alpha[k] - n[7:10]
            err[9:12] = mount @ model.gyro_bias - n[10:13]
            err[12:15] = mount @ model.accel_bias - n[13:16]
            err[15:17] = pos[k] - n[16:18]
            errs.append(err)
            covs.append(e.ekf.P.copy())
    return e, np.array(errs), np.array(covs), tilt


TRUE_R = 0.21  # the plant rolls on 5 % more than the model's 0.20 m


def straight_roll(duration: float = 10.0, rest: float = 0.5, ramp: float = 1.0,
                  w_max: float = 1.0, R: float = TRUE_R, dt: float = 0.002):
    """Rolling along -y from rest: omega = (w(t), 0, 0), w a smoothstep from 0 to
    ``w_max`` over ``ramp`` s after ``rest`` s; returns t, quat, omega, alpha, pos."""
    t = np.arange(0.0, duration, dt)
    s = np.clip((t - rest) / ramp, 0.0, 1.0)
    w = w_max * (3 * s**2 - 2 * s**3)
    dw = np.where((t > rest) & (t < rest + ramp), w_max * (6 * s - 6 * s**2) / ramp, 0.0)
    # theta = integral of w, exact for the cubic smoothstep
    theta = np.where(t <= rest, 0.0, np.where(
        t < rest + ramp, w_max * ramp * (s**3 - 0.5 * s**4),
        w_max * (0.5 * ramp + (t - rest - ramp))))
    q0 = Rotation.from_rotvec([0.1, -0.2, 0.3])  # any start orientation
    quat = wxyz(Rotation.from_rotvec(np.outer(theta, [1.0, 0.0, 0.0])) * q0)
    zeros = np.zeros_like(t)
    omega = np.stack([w, zeros, zeros], axis=1)
    alpha = np.stack([dw, zeros, zeros], axis=1)
    pos = np.stack([zeros, -R * theta], axis=1)  # p' = R (omega_y, -omega_x)
    return t, quat, omega, alpha, pos


def imu_samples(seed: int, spec: ImuSpec | None = None, **roll) -> tuple[list, np.ndarray]:
    """Emulator IMU samples of :func:`straight_roll` and the true positions."""
    spec = spec or ImuSpec()
    t, quat, omega, alpha, pos = straight_roll(**roll)
    model = ImuModel(spec, R=roll.get("R", TRUE_R), g=BALL.g, seed=seed)
    out = []
    for k in range(len(t)):
        m = model.measure(quat[k], omega[k], alpha[k])
        out.append(ImuSample(float(t[k]), m.gyro, m.accel))
    return out, pos
