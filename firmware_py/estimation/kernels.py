"""Compiled hot path of the shell EKF: propagation, measurement models, update, injection.

Nominal state ``xn`` (18,): ``[q(4) body->world, omega_b(3), alpha_b(3), b_g(3),
b_a(3), pos(2) = (u_b, v_b)]`` with the angular velocity and acceleration in **body**
coordinates (world values are ``R omega_b``, ``R alpha_b``) and the biases in the body
frame.  Error state (17,), the index order of ``P``: ``[dtheta(3), domega_b(3),
dalpha_b(3), db_g(3), db_a(3), dpos(2)]``, the attitude error in the world frame,
``R_true = Exp(dtheta) R_hat``.

Why body rates with a world attitude error: a rotation of the whole motion about the
vertical changes no measurement (gyro, accelerometer), so yaw is unobservable without
a magnetometer.  With this parametrisation that symmetry is the constant direction
``dtheta = e_z`` (all else zero), which every ``F`` keeps and every ``H`` annihilates
exactly, whatever the linearisation point; a world-frame omega state breaks that and
gains spurious yaw information (docs/estimation.md, "Consistency").

Process model (constant angular acceleration driven by white jerk of density ``qj``):
``R' = R hat(omega_b)``, ``omega_b' = alpha_b``, ``alpha_b' = w``, biases random walks,
and the position integrates the rolling constraint of Montana's eq. (1),
``u_b' = R_s omega_y``, ``v_b' = -R_s omega_x`` with ``omega = R omega_b`` (world).

Measurement models (body frame; sensor-frame readings are rotated by the mount first):
``gyro = omega_b + b_g``;
``accel = alpha_b x (R^T r + p) + g R^T e_z + omega_b x (omega_b x p) + b_a`` with
``r = (0, 0, R_s)`` and ``p`` the lever arm: the specific force at the mount point of a
shell rolling without slip (centre acceleration ``alpha x r``);
``mag = R^T m_world``.  Jacobians are closed-form (finite-difference checked in
tests/estimation).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from firmware_py.model.rotations import hat, quat_exp, quat_multiply, quat_to_matrix

__all__ = [
    "N_ERR",
    "N_NOM",
    "predict_kernel",
    "gyro_model",
    "accel_model",
    "mag_model",
    "update3",
    "inject",
    "imu_update_kernel",
    "world_cov",
]

N_NOM = 18
N_ERR = 17


@njit(cache=True)
def predict_kernel(xn, P, dt, R, qj, qbg, qba, F):
    """Propagate ``xn`` and ``P`` by ``dt`` in place (module docstring).

    ``qj`` angular jerk PSD [rad^2/s^5]; ``qbg``, ``qba`` bias random-walk PSDs
    [(rad/s)^2/s, (m/s^2)^2/s]; ``F`` (17, 17) work array, left holding the transition.
    """
    Rm = transition_kernel(xn, dt, R, F)
    P[:, :] = np.dot(np.dot(F, P), F.T)
    process_noise_kernel(P, dt, R, qj, qbg, qba, Rm)


#: Rows of ``F - I`` that are not zero (attitude, rate, position), and its columns
#: (attitude, rate, angular acceleration): ``F P F^T`` touches only these.
F_ROWS = (0, 1, 2, 3, 4, 5, 15, 16)
F_COLS = 9


@njit(cache=True)
def transition_kernel(xn, dt, R, F):
    """The nominal state's propagation by ``dt`` (in place) and the transition ``F``
    (:func:`predict_kernel`'s first half); returns the attitude matrix before the step."""
    dt2 = dt * dt
    Rm = quat_to_matrix(xn[0:4])
    w_w = np.dot(Rm, xn[4:7])
    a_w = np.dot(Rm, xn[7:10])
    phi = np.empty(3)
    for i in range(3):
        phi[i] = xn[4 + i] * dt + 0.5 * xn[7 + i] * dt2
    qn = quat_multiply(xn[0:4], quat_exp(phi))
    nrm = math.sqrt(qn[0] ** 2 + qn[1] ** 2 + qn[2] ** 2 + qn[3] ** 2)
    for i in range(4):
        xn[i] = qn[i] / nrm
    # rolling constraint, eq. (1): centre velocity omega x r = R (w_y, -w_x)
    xn[16] += R * (dt * w_w[1] + 0.5 * dt2 * a_w[1])
    xn[17] -= R * (dt * w_w[0] + 0.5 * dt2 * a_w[0])
    for i in range(3):
        xn[4 + i] += xn[7 + i] * dt

    F[:, :] = 0.0
    for i in range(N_ERR):
        F[i, i] = 1.0
    for i in range(3):
        for j in range(3):
            F[i, 3 + j] = Rm[i, j] * dt
            F[i, 6 + j] = Rm[i, j] * 0.5 * dt2
        F[3 + i, 6 + i] = dt
    # position rows: d(R omega_b) = -hat(omega_w) dtheta + R domega_b
    for j in range(3):
        F[15, 3 + j] = R * dt * Rm[1, j]
        F[15, 6 + j] = R * 0.5 * dt2 * Rm[1, j]
        F[16, 3 + j] = -R * dt * Rm[0, j]
        F[16, 6 + j] = -R * 0.5 * dt2 * Rm[0, j]
    F[15, 0] = -R * dt * w_w[2]    # (dtheta x w)_y = dth_z w_x - dth_x w_z
    F[15, 2] = R * dt * w_w[0]
    F[16, 1] = -R * dt * w_w[2]    # -(dtheta x w)_x = -(dth_y w_z - dth_z w_y)
    F[16, 2] = R * dt * w_w[1]
    return Rm


@njit(cache=True)
def process_noise_kernel(P, dt, R, qj, qbg, qba, Rm):
    """``P += Q(dt)`` and symmetrise (:func:`predict_kernel`'s last part; ``Rm`` the
    attitude matrix before the step)."""
    dt2 = dt * dt
    # Discrete noise of the jerk-driven triple integrator (theta, omega, alpha) per
    # body axis; theta is world-frame, hence the rotation R in its cross terms; the
    # position integrates R omega_b like theta does, scaled by R_s through S.
    q55 = qj * dt2 * dt2 * dt / 20.0
    q44 = qj * dt2 * dt2 / 8.0
    q33 = qj * dt2 * dt / 6.0
    qww = qj * dt2 * dt / 3.0
    qwa = qj * dt2 / 2.0
    qaa = qj * dt
    for i in range(3):
        P[i, i] += q55
        for j in range(3):
            P[i, 3 + j] += q44 * Rm[i, j]
            P[3 + j, i] += q44 * Rm[i, j]
            P[i, 6 + j] += q33 * Rm[i, j]
            P[6 + j, i] += q33 * Rm[i, j]
        P[3 + i, 3 + i] += qww
        P[3 + i, 6 + i] += qwa
        P[6 + i, 3 + i] += qwa
        P[6 + i, 6 + i] += qaa
        P[9 + i, 9 + i] += qbg * dt
        P[12 + i, 12 + i] += qba * dt
    for p, row, s in ((15, 1, R), (16, 0, -R)):
        P[p, p] += R * R * q55
        P[p, row] += s * q55
        P[row, p] += s * q55
        for j in range(3):
            P[p, 3 + j] += s * q44 * Rm[row, j]
            P[3 + j, p] += s * q44 * Rm[row, j]
            P[p, 6 + j] += s * q33 * Rm[row, j]
            P[6 + j, p] += s * q33 * Rm[row, j]
    for i in range(N_ERR):
        for j in range(i + 1, N_ERR):
            m = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = m
            P[j, i] = m


@njit(cache=True)
def _hat_into(v, out, r0, c0, scale):
    out[r0 + 0, c0 + 1] = -v[2] * scale
    out[r0 + 0, c0 + 2] = v[1] * scale
    out[r0 + 1, c0 + 0] = v[2] * scale
    out[r0 + 1, c0 + 2] = -v[0] * scale
    out[r0 + 2, c0 + 0] = -v[1] * scale
    out[r0 + 2, c0 + 1] = v[0] * scale


@njit(cache=True)
def gyro_model(xn, h, H):
    """Predicted body-frame gyro ``h`` (3,) and Jacobian ``H`` (3, 17), in place."""
    H[:, :] = 0.0
    for i in range(3):
        H[i, 3 + i] = 1.0
        H[i, 9 + i] = 1.0
        h[i] = xn[4 + i] + xn[10 + i]


@njit(cache=True)
def accel_model(xn, lever, R, g, h, H):
    """Predicted body-frame specific force ``h`` (3,) at the lever arm and ``H`` (3, 17)."""
    Rm = quat_to_matrix(xn[0:4])
    w = xn[4:7]
    a = xn[7:10]
    p = lever
    # c = R^T r + p: the IMU position from the contact point, body frame
    c = np.empty(3)
    zb = np.empty(3)
    for i in range(3):
        zb[i] = Rm[2, i]
        c[i] = R * Rm[2, i] + p[i]
    wp = w[0] * p[0] + w[1] * p[1] + w[2] * p[2]
    ww = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    h[0] = a[1] * c[2] - a[2] * c[1] + g * zb[0] + wp * w[0] - ww * p[0] + xn[13]
    h[1] = a[2] * c[0] - a[0] * c[2] + g * zb[1] + wp * w[1] - ww * p[1] + xn[14]
    h[2] = a[0] * c[1] - a[1] * c[0] + g * zb[2] + wp * w[2] - ww * p[2] + xn[15]

    H[:, :] = 0.0
    # d(R^T e_z)/dtheta = R^T hat(e_z); hat(e_z) has zero third column, so a world
    # yaw error changes nothing: the unobservable direction stays exact.
    Rt = Rm.T
    ha = hat(a)
    # R^T hat(e_z) columns: (R^T e_y, -R^T e_x, 0)
    G = np.zeros((3, 3))
    for i in range(3):
        G[i, 0] = Rt[i, 1]
        G[i, 1] = -Rt[i, 0]
    # accel depends on theta through (R alpha_b x R^T r) = hat(alpha_b) R^T r R_s and g R^T e_z
    Ht = np.dot(ha, G) * R
    for i in range(3):
        for j in range(2):
            H[i, j] = Ht[i, j] + g * G[i, j]
    # d/domega_b of w x (w x p) = w p^T + (w . p) I - 2 p w^T
    for i in range(3):
        for j in range(3):
            H[i, 3 + j] = w[i] * p[j] - 2.0 * p[i] * w[j]
        H[i, 3 + i] += wp
    # d/dalpha_b of alpha_b x c = -hat(c)
    H[0, 7] = c[2]
    H[0, 8] = -c[1]
    H[1, 6] = -c[2]
    H[1, 8] = c[0]
    H[2, 6] = c[1]
    H[2, 7] = -c[0]
    for i in range(3):
        H[i, 12 + i] = 1.0


@njit(cache=True)
def mag_model(xn, field, h, H):
    """Predicted body-frame magnetic field ``h`` (3,) and ``H`` (3, 17), in place."""
    Rt = quat_to_matrix(xn[0:4]).T.copy()
    H[:, :] = 0.0
    tmp = np.zeros((3, 3))
    _hat_into(field, tmp, 0, 0, 1.0)
    H[:, 0:3] = np.dot(Rt, tmp)
    hb = np.dot(Rt, field)
    for i in range(3):
        h[i] = hb[i]


@njit(cache=True)
def inject(xn, dx):
    """Fold the error estimate ``dx`` (17,) into the nominal state (multiplicative attitude)."""
    dq = quat_exp(dx[0:3])
    qn = quat_multiply(dq, xn[0:4])
    nrm = math.sqrt(qn[0] ** 2 + qn[1] ** 2 + qn[2] ** 2 + qn[3] ** 2)
    for i in range(4):
        xn[i] = qn[i] / nrm
    for i in range(3, N_ERR):
        xn[i + 1] += dx[i]


@njit(cache=True)
def update3(xn, P, y, H, r_var, gate, S):
    """One EKF update with a 3-vector innovation ``y`` = z - h, Jacobian ``H`` (3, 17),
    isotropic noise variance ``r_var``, chi-square gate ``gate``.

    Returns the squared Mahalanobis distance; the state and ``P`` are changed only when
    it is within the gate. ``S`` (3, 3) receives the innovation covariance.
    """
    PHt = np.dot(P, H.T)
    S[:, :] = np.dot(H, PHt)
    for i in range(3):
        S[i, i] += r_var
    a, b, c = S[0, 0], S[0, 1], S[0, 2]
    d, e, f = S[1, 0], S[1, 1], S[1, 2]
    g_, h, k = S[2, 0], S[2, 1], S[2, 2]
    det = a * (e * k - f * h) - b * (d * k - f * g_) + c * (d * h - e * g_)
    Si = np.empty((3, 3))
    Si[0, 0] = (e * k - f * h) / det
    Si[0, 1] = (c * h - b * k) / det
    Si[0, 2] = (b * f - c * e) / det
    Si[1, 0] = (f * g_ - d * k) / det
    Si[1, 1] = (a * k - c * g_) / det
    Si[1, 2] = (c * d - a * f) / det
    Si[2, 0] = (d * h - e * g_) / det
    Si[2, 1] = (b * g_ - a * h) / det
    Si[2, 2] = (a * e - b * d) / det
    Siy = np.dot(Si, y)
    d2 = y[0] * Siy[0] + y[1] * Siy[1] + y[2] * Siy[2]
    if not (d2 <= gate):  # also rejects NaN
        return d2
    K = np.dot(PHt, Si)
    dx = np.dot(K, y)
    P -= np.dot(K, PHt.T)
    for i in range(N_ERR):
        for j in range(i + 1, N_ERR):
            m = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = m
            P[j, i] = m
    inject(xn, dx)
    return d2


@njit(cache=True)
def imu_update_kernel(xn, P, gyro_b, accel_b, use_gyro, use_accel, rg, ra, gate, lever,
                      R, g, H, S, out):
    """Sequential gyro then accelerometer update (body-frame readings).

    ``out`` (2,) receives the squared Mahalanobis distances (NaN when not used); the
    return value is a bit mask: 1 gyro accepted, 2 accelerometer accepted.
    """
    h = np.empty(3)
    y = np.empty(3)
    mask = 0
    out[0] = np.nan
    out[1] = np.nan
    if use_gyro:
        gyro_model(xn, h, H)
        for i in range(3):
            y[i] = gyro_b[i] - h[i]
        out[0] = update3(xn, P, y, H, rg, gate, S)
        if out[0] <= gate:
            mask |= 1
    if use_accel:
        accel_model(xn, lever, R, g, h, H)
        for i in range(3):
            y[i] = accel_b[i] - h[i]
        out[1] = update3(xn, P, y, H, ra, gate, S)
        if out[1] <= gate:
            mask |= 2
    return mask


@njit(cache=True)
def world_cov(xn, P, out):
    """Covariance ``out`` (17, 17) of ``[dtheta, omega, alpha (world), b_g, b_a, pos]``
    from the internal ``P``: ``d(R v_b) = -hat(R v_b) dtheta + R dv_b``."""
    Rm = quat_to_matrix(xn[0:4])
    T = np.zeros((N_ERR, N_ERR))
    for i in range(N_ERR):
        T[i, i] = 1.0
    for blk in (3, 6):
        v = np.dot(Rm, xn[blk + 1:blk + 4])
        for i in range(3):
            for j in range(3):
                T[blk + i, blk + j] = Rm[i, j]
        T[blk + 0, 1] = v[2]
        T[blk + 0, 2] = -v[1]
        T[blk + 1, 0] = -v[2]
        T[blk + 1, 2] = v[0]
        T[blk + 2, 0] = v[1]
        T[blk + 2, 1] = -v[0]
    out[:, :] = np.dot(np.dot(T, P), T.T)


#: Status bits returned by :func:`imu_frame_kernel`.
ST_NONFINITE = 1
ST_GYRO_SATURATED = 2
ST_ACCEL_SATURATED = 4
ST_GYRO_ACCEPTED = 8
ST_ACCEL_ACCEPTED = 16
ST_GYRO_GATED = 32
ST_ACCEL_GATED = 64


@njit(cache=True)
def imu_frame_kernel(xn, P, gyro_s, accel_s, mount, sat_g, sat_a, rg, ra, gate, lever, R, g,
                     H, S, d2):
    """One raw IMU frame: validation, mount rotation, sequential gyro/accel update.

    gyro_s, accel_s (3,) sensor frame; mount (3, 3) sensor -> body; readings with a
    non-finite value reject the frame, an axis at or beyond ``sat_*`` rejects that
    sensor. ``d2`` (2,) receives the squared Mahalanobis distances. Returns the ST_*
    bit mask.
    """
    for i in range(3):
        if not (math.isfinite(gyro_s[i]) and math.isfinite(accel_s[i])):
            return ST_NONFINITE
    status = 0
    use_g = True
    use_a = True
    for i in range(3):
        if abs(gyro_s[i]) >= sat_g:
            use_g = False
        if abs(accel_s[i]) >= sat_a:
            use_a = False
    if not use_g:
        status |= ST_GYRO_SATURATED
    if not use_a:
        status |= ST_ACCEL_SATURATED
    gb = np.dot(mount, gyro_s)
    ab = np.dot(mount, accel_s)
    mask = imu_update_kernel(xn, P, gb, ab, use_g, use_a, rg, ra, gate, lever, R, g, H, S, d2)
    if mask & 1:
        status |= ST_GYRO_ACCEPTED
    elif use_g:
        status |= ST_GYRO_GATED
    if mask & 2:
        status |= ST_ACCEL_ACCEPTED
    elif use_a:
        status |= ST_ACCEL_GATED
    return status


@njit(cache=True)
def health_kernel(xn, P, max_tilt_var, max_omega_var):
    """0 healthy, 1 non-finite state or covariance, 2 a covariance bound exceeded.

    The omega bound applies to the body-frame rate variance (its trace is the world's).
    """
    for i in range(N_NOM):
        if not math.isfinite(xn[i]):
            return 1
    for i in range(N_ERR):
        if not math.isfinite(P[i, i]):
            return 1
    if P[0, 0] + P[1, 1] > max_tilt_var:
        return 2
    if max(P[3, 3], max(P[4, 4], P[5, 5])) > max_omega_var:
        return 2
    return 0


@njit(cache=True)
def period_kernel(xn, P, dt, R, qj, qbg, qba, F, check_health, max_tilt_var, max_omega_var,
                  imu, gyro_s, accel_s, mount, sat_g, sat_a, rg, ra, gate, lever, g, H, S,
                  d2):
    """One period's propagation, health check and IMU frame in one call: what
    :func:`predict_kernel`, then :func:`health_kernel` (if ``check_health``), then
    :func:`imu_frame_kernel` (if ``imu``) do when called one after the other.

    Returns ``(health code, ST_* status)``, 0 for a part not run. Why one call: the
    estimator's three per-period kernel dispatches cost as much as their arithmetic.
    """
    predict_kernel(xn, P, dt, R, qj, qbg, qba, F)
    code = health_kernel(xn, P, max_tilt_var, max_omega_var) if check_health else 0
    status = 0
    if imu:
        status = imu_frame_kernel(xn, P, gyro_s, accel_s, mount, sat_g, sat_a, rg, ra, gate,
                                  lever, R, g, H, S, d2)
    return code, status
