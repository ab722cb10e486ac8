"""Compiled parts of the position-fix fusion (equations in ``firmware_py.estimation.fix``).

The radius-scale block is ``(s, sigma_s^2, c = cov(dx, s))`` beside the 17 error states;
these kernels change ``P``, ``c`` and the nominal state in place and return the scalars.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from firmware_py.estimation.kernels import N_ERR, inject
from firmware_py.model.rotations import quat_to_matrix

__all__ = ["aug_predict", "aug_after_update", "contact_at", "fix_innovation", "fix_update"]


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
def aug_after_update(xn, xn_before, P_before, P, c, sig):
    """After an update that measured ``dx`` alone (``P_before`` -> ``P``, nominal
    ``xn_before`` -> ``xn``): ``b = P_before^-1 c``, ``c <- P b``,
    ``sigma_s^2 <- sigma_s^2 - c^T b + b^T P b``. Returns ``(sigma_s^2, ds = b^T dx)``."""
    dx = np.empty(N_ERR)
    qa = xn[0:4]
    qb = xn_before[0:4]
    # dtheta of q_a = Exp(dtheta) q_b: twice the vector part of q_a conj(q_b)
    w = qa[0] * qb[0] + qa[1] * qb[1] + qa[2] * qb[2] + qa[3] * qb[3]
    sign = 2.0 if w >= 0.0 else -2.0
    dx[0] = sign * (qb[0] * qa[1] - qa[0] * qb[1] - (qa[2] * qb[3] - qa[3] * qb[2]))
    dx[1] = sign * (qb[0] * qa[2] - qa[0] * qb[2] - (qa[3] * qb[1] - qa[1] * qb[3]))
    dx[2] = sign * (qb[0] * qa[3] - qa[0] * qb[3] - (qa[1] * qb[2] - qa[2] * qb[1]))
    for i in range(3, N_ERR):
        dx[i] = xn[i + 1] - xn_before[i + 1]
    b = np.linalg.solve(P_before, c)
    cb = 0.0
    for i in range(N_ERR):
        cb += c[i] * b[i]
    c_new = np.dot(P, b)
    bPb = 0.0
    ds = 0.0
    for i in range(N_ERR):
        bPb += b[i] * c_new[i]
        ds += b[i] * dx[i]
        c[i] = c_new[i]
    return max(sig - cb + bPb, 0.0), ds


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
