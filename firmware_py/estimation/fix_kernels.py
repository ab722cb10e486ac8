"""Compiled parts of the position-fix fusion (equations in ``firmware_py.estimation.fix``).

The radius-scale block is ``(s, sigma_s^2, c = cov(dx, s))`` beside the 17 error states;
these kernels change ``P``, ``c`` and the nominal state in place and return the scalars.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from firmware_py.estimation.kernels import (
    N_ERR,
    ST_ACCEL_ACCEPTED,
    ST_GYRO_ACCEPTED,
    accel_model,
    gyro_model,
    inject,
)
from firmware_py.model.rotations import quat_to_matrix

__all__ = ["aug_predict", "aug_imu_update", "contact_at", "fix_innovation", "fix_update"]


@njit(cache=True)
def aug_predict(xn, p_before, P, F, c, s, sig):
    """After a propagation by the period: ``G`` = the displacement per unit scale,
    ``c <- F c + G sigma_s^2``, ``P += G (F c)^T + (F c) G^T + sigma_s^2 G G^T``."""
    g0 = (xn[16] - p_before[0]) / s
    g1 = (xn[17] - p_before[1]) / s
    Fc = np.dot(F, c)
    for j in range(N_ERR):
        P[15, j] += g0 * Fc[j]
        P[16, j] += g1 * Fc[j]
    for i in range(N_ERR):
        P[i, 15] += Fc[i] * g0
        P[i, 16] += Fc[i] * g1
    P[15, 15] += sig * g0 * g0
    P[15, 16] += sig * g0 * g1
    P[16, 15] += sig * g0 * g1
    P[16, 16] += sig * g1 * g1
    for i in range(N_ERR):
        c[i] = Fc[i]
    c[15] += sig * g0
    c[16] += sig * g1


@njit(cache=True)
def _aug_seq(xn, P, c, sig, H, y, r_var):
    """One accepted 3-vector update of ``(dx, s)`` on copies ``xn``, ``P`` (advanced as the
    filter's own update advanced them); ``c`` in place. Returns ``(sigma_s^2, ds)``."""
    PHt = np.dot(P, H.T)
    S = np.dot(H, PHt)
    for i in range(3):
        S[i, i] += r_var
    Si = np.linalg.inv(S)
    Hc = np.dot(H, c)
    K = np.dot(PHt, Si)
    Ks = np.dot(Si, Hc)        # S^-1 H c (S symmetric)
    ds = 0.0
    dsig = 0.0
    for i in range(3):
        ds += Ks[i] * y[i]
        dsig += Ks[i] * Hc[i]
    c -= np.dot(K, Hc)
    P -= np.dot(K, PHt.T)
    inject(xn, np.dot(K, y))
    return sig - dsig, ds


@njit(cache=True)
def aug_imu_update(xn_before, P_before, c, sig, gyro_b, accel_b, status, rg, ra, lever, R, g):
    """The radius-scale block's share of one IMU frame's sequential gyro then accel update
    (the frame's ``status`` bits say which were accepted): the 18-state update with the
    17-state one's ``H``, ``S`` and innovations, recomputed on copies of the state before
    the frame. ``c`` in place; returns ``(sigma_s^2, ds)``."""
    xn = xn_before.copy()
    P = P_before.copy()
    H = np.zeros((3, N_ERR))
    h = np.empty(3)
    y = np.empty(3)
    ds = 0.0
    if status & ST_GYRO_ACCEPTED:
        gyro_model(xn, h, H)
        for i in range(3):
            y[i] = gyro_b[i] - h[i]
        sig, d = _aug_seq(xn, P, c, sig, H, y, rg)
        ds += d
    if status & ST_ACCEL_ACCEPTED:
        accel_model(xn, lever, R, g, h, H)
        for i in range(3):
            y[i] = accel_b[i] - h[i]
        sig, d = _aug_seq(xn, P, c, sig, H, y, ra)
        ds += d
    return max(sig, 0.0), ds


@njit(cache=True)
def contact_at(xn, Rs, dtc, out):
    """Contact point ``dtc`` [s] after the state ``xn``: ``p + dtc R_s (w_y, -w_x)``."""
    Rm = quat_to_matrix(xn[0:4])
    w = np.dot(Rm, xn[4:7])
    out[0] = xn[16] + dtc * Rs * w[1]
    out[1] = xn[17] - dtc * Rs * w[0]


@njit(cache=True)
def fix_innovation(xn, P, Rs, z, r_var, dtc, y):
    """Innovation ``y`` (2,) of a fix and its squared Mahalanobis distance."""
    h = np.empty(2)
    contact_at(xn, Rs, dtc, h)
    y[0] = z[0] - h[0]
    y[1] = z[1] - h[1]
    a = P[15, 15] + r_var
    b = P[15, 16]
    d = P[16, 16] + r_var
    det = a * d - b * b
    return (d * y[0] * y[0] - 2.0 * b * y[0] * y[1] + a * y[1] * y[1]) / det


@njit(cache=True)
def fix_update(xn, P, c, sig, Rs, z, r_var, dtc, gate):
    """Gate and apply one fix to ``(dx, s)`` jointly. Returns ``(d2, sigma_s^2, ds)``;
    nothing changes when ``d2`` is outside the gate (or NaN)."""
    y = np.empty(2)
    d2 = fix_innovation(xn, P, Rs, z, r_var, dtc, y)
    if not (d2 <= gate):
        return d2, sig, 0.0
    a = P[15, 15] + r_var
    b = P[15, 16]
    d = P[16, 16] + r_var
    det = a * d - b * b
    s00, s01, s11 = d / det, -b / det, a / det
    K = np.empty((N_ERR, 2))
    PHt = np.empty((N_ERR, 2))
    for i in range(N_ERR):
        PHt[i, 0] = P[i, 15]
        PHt[i, 1] = P[i, 16]
        K[i, 0] = PHt[i, 0] * s00 + PHt[i, 1] * s01
        K[i, 1] = PHt[i, 0] * s01 + PHt[i, 1] * s11
    c0, c1 = c[15], c[16]
    ks0 = c0 * s00 + c1 * s01
    ks1 = c0 * s01 + c1 * s11
    for i in range(N_ERR):
        for j in range(N_ERR):
            P[i, j] -= K[i, 0] * PHt[j, 0] + K[i, 1] * PHt[j, 1]
    for i in range(N_ERR):
        for j in range(i + 1, N_ERR):
            m = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = m
            P[j, i] = m
    dx = np.empty(N_ERR)
    for i in range(N_ERR):
        dx[i] = K[i, 0] * y[0] + K[i, 1] * y[1]
        c[i] -= K[i, 0] * c0 + K[i, 1] * c1
    inject(xn, dx)
    sig_new = sig - (ks0 * c0 + ks1 * c1)
    if not math.isfinite(sig_new) or sig_new < 0.0:
        sig_new = 0.0
    return d2, sig_new, ks0 * y[0] + ks1 * y[1]
