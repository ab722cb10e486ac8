"""The compiled re-filtering of the position-fix fusion (``fix.PositionFixFilter``).

:func:`replay_kernel` re-runs the stored periods of a :class:`~firmware_py.estimation.
fix_history.History` from entry ``j`` to the live one in one call: per period the
propagation (``kernels.predict_kernel``, eq. (1) for the position), the radius-scale
block's propagation, each stored IMU frame (``kernels.imu_frame_kernel`` and the block's
share, ``fix_kernels.aug_imu_update``), the optional magnetometer update, then the
period's fixes (``fix_kernels.fix_update``), saving every posterior but the live one.
These are the steps, in the same order, of the Python loop
``PositionFixFilter._refilter_python``; tests/estimation/test_fix_replay.py holds the two
equal to a tolerance of reordered float arithmetic. Why: the Python loop costs 40-90 us
of interpreter per stored period, 20-40 periods per fix at 40-80 ms latency, against a
2 ms control period.

The same equations as the live filter's kernels, but not the same code for the three
that dominate, because their small products go through BLAS calls whose overhead is
most of their time: ``F P F^T`` (:func:`_fpft`, only the rows and columns where
``F != I``: ``kernels.F_ROWS``), the 3-vector update (:func:`_update3`, loops) and the
radius block's update (in the same pass as the 17-state one, :func:`_block`, instead of
recomputed on a copy). The live path keeps its kernels (its results, and the committed
traces, stay bit for bit).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from firmware_py.estimation.fix_kernels import aug_predict, fix_update
from firmware_py.estimation.kernels import (
    F_COLS,
    F_ROWS,
    N_ERR,
    ST_ACCEL_ACCEPTED,
    ST_ACCEL_GATED,
    ST_ACCEL_SATURATED,
    ST_GYRO_ACCEPTED,
    ST_GYRO_GATED,
    ST_GYRO_SATURATED,
    ST_NONFINITE,
    accel_model,
    gyro_model,
    inject,
    mag_model,
    process_noise_kernel,
    transition_kernel,
)

__all__ = ["replay_kernel", "SCALE_MIN", "SCALE_MAX"]

#: Clamp of the radius scale ``s`` (a diverging scale must not invert the position).
SCALE_MIN = 0.5
SCALE_MAX = 2.0


@njit(cache=True)
def _fpft(F, P, A):
    """``P <- F P F^T`` for the filter's ``F`` (identity but in ``F_ROWS``, whose
    off-diagonal entries lie in the first ``F_COLS`` columns); ``A`` (17, 17) work."""
    A[:, :] = P
    for i in F_ROWS:
        for j in range(F_COLS):
            f = F[i, j]
            if j != i and f != 0.0:
                for k in range(N_ERR):
                    A[i, k] += f * P[j, k]
    P[:, :] = A
    for k in F_ROWS:
        for j in range(F_COLS):
            f = F[k, j]
            if j != k and f != 0.0:
                for i in range(N_ERR):
                    P[i, k] += A[i, j] * f


@njit(cache=True)
def _inv3(S, Si):
    """Closed-form inverse of a 3x3 ``S`` into ``Si`` (as ``kernels.update3``)."""
    a, b, c = S[0, 0], S[0, 1], S[0, 2]
    d, e, f = S[1, 0], S[1, 1], S[1, 2]
    g_, h, k = S[2, 0], S[2, 1], S[2, 2]
    det = a * (e * k - f * h) - b * (d * k - f * g_) + c * (d * h - e * g_)
    Si[0, 0] = (e * k - f * h) / det
    Si[0, 1] = (c * h - b * k) / det
    Si[0, 2] = (b * f - c * e) / det
    Si[1, 0] = (f * g_ - d * k) / det
    Si[1, 1] = (a * k - c * g_) / det
    Si[1, 2] = (c * d - a * f) / det
    Si[2, 0] = (d * h - e * g_) / det
    Si[2, 1] = (b * g_ - a * h) / det
    Si[2, 2] = (a * e - b * d) / det


@njit(cache=True)
def _gain(P, H, r_var, S, Si, PHt):
    """``PHt = P H^T``, ``S = H P H^T + r I``, ``Si = S^-1`` (3-vector measurement)."""
    for i in range(N_ERR):
        for m in range(3):
            acc = 0.0
            for j in range(N_ERR):
                acc += P[i, j] * H[m, j]
            PHt[i, m] = acc
    for m in range(3):
        for q in range(3):
            acc = 0.0
            for j in range(N_ERR):
                acc += H[m, j] * PHt[j, q]
            S[m, q] = acc
        S[m, m] += r_var
    _inv3(S, Si)


@njit(cache=True)
def _block(c, blk, H, Si, K, y):
    """The radius-scale block's share of an accepted 3-vector update (``H`` has no
    column for ``s``): ``K_s = (H c)^T S^-1``, ``ds += K_s y``, ``sigma_s^2 -= K_s H c``
    (``blk = [sigma_s^2, ds]``), ``c -= K H c``."""
    Hc = np.empty(3)
    for m in range(3):
        acc = 0.0
        for j in range(N_ERR):
            acc += H[m, j] * c[j]
        Hc[m] = acc
    for m in range(3):
        ks = Si[m, 0] * Hc[0] + Si[m, 1] * Hc[1] + Si[m, 2] * Hc[2]
        blk[1] += ks * y[m]
        blk[0] -= ks * Hc[m]
    for i in range(N_ERR):
        c[i] -= K[i, 0] * Hc[0] + K[i, 1] * Hc[1] + K[i, 2] * Hc[2]


@njit(cache=True)
def _update3(xn, P, y, H, r_var, gate, S, Si, PHt, K, dx, c, blk, radius):
    """``kernels.update3`` (gated 3-vector update) in loops, with the radius block's
    share (:func:`_block`) if ``radius``; work arrays ``Si`` (3, 3), ``PHt``, ``K``
    (17, 3), ``dx`` (17,). Returns the squared Mahalanobis distance."""
    _gain(P, H, r_var, S, Si, PHt)
    d2 = 0.0
    for m in range(3):
        for q in range(3):
            d2 += y[m] * Si[m, q] * y[q]
    if not (d2 <= gate):
        return d2
    for i in range(N_ERR):
        for m in range(3):
            K[i, m] = PHt[i, 0] * Si[0, m] + PHt[i, 1] * Si[1, m] + PHt[i, 2] * Si[2, m]
        dx[i] = K[i, 0] * y[0] + K[i, 1] * y[1] + K[i, 2] * y[2]
    if radius:
        _block(c, blk, H, Si, K, y)
    for i in range(N_ERR):
        for j in range(i, N_ERR):
            a = P[i, j] - (K[i, 0] * PHt[j, 0] + K[i, 1] * PHt[j, 1] + K[i, 2] * PHt[j, 2])
            b = P[j, i] - (K[j, 0] * PHt[i, 0] + K[j, 1] * PHt[i, 1] + K[j, 2] * PHt[i, 2])
            m_ = 0.5 * (a + b)
            P[i, j] = m_
            P[j, i] = m_
    inject(xn, dx)
    return d2


@njit(cache=True)
def _imu_frame(xn, P, gs, acs, mount, sat_g, sat_a, rg, ra, gate, lever, R, g, H, S, d2,
               gb, ab, h3, y3, Si, PHt, K, dx, c, blk, radius):
    """``kernels.imu_frame_kernel`` (validation, mount rotation, gyro then accel update;
    ST_* bits) with :func:`_update3`; ``gb``, ``ab`` receive the body-frame readings.
    With ``radius`` the block's share of each accepted half goes into ``c``, ``blk``:
    the joint update of ``(dx, s)`` that ``fix_kernels.aug_imu_update`` recomputes on a
    copy of the state before the frame in the live path, done here in the same pass."""
    for i in range(3):
        if not (math.isfinite(gs[i]) and math.isfinite(acs[i])):
            return ST_NONFINITE
    status = 0
    use_g = True
    use_a = True
    for i in range(3):
        if abs(gs[i]) >= sat_g:
            use_g = False
        if abs(acs[i]) >= sat_a:
            use_a = False
    for i in range(3):
        gb[i] = mount[i, 0] * gs[0] + mount[i, 1] * gs[1] + mount[i, 2] * gs[2]
        ab[i] = mount[i, 0] * acs[0] + mount[i, 1] * acs[1] + mount[i, 2] * acs[2]
    d2[0] = np.nan
    d2[1] = np.nan
    if use_g:
        gyro_model(xn, h3, H)
        for i in range(3):
            y3[i] = gb[i] - h3[i]
        d2[0] = _update3(xn, P, y3, H, rg, gate, S, Si, PHt, K, dx, c, blk, radius)
        status |= ST_GYRO_ACCEPTED if d2[0] <= gate else ST_GYRO_GATED
    else:
        status |= ST_GYRO_SATURATED
    if use_a:
        accel_model(xn, lever, R, g, h3, H)
        for i in range(3):
            y3[i] = ab[i] - h3[i]
        d2[1] = _update3(xn, P, y3, H, ra, gate, S, Si, PHt, K, dx, c, blk, radius)
        status |= ST_ACCEL_ACCEPTED if d2[1] <= gate else ST_ACCEL_GATED
    else:
        status |= ST_ACCEL_SATURATED
    return status


@njit(cache=True)
def replay_kernel(j, n, head, depth, h_dt, h_nom, h_P, h_aug, h_nimu, h_imu, h_nfix, h_fix,
                  first_fix, xn, P, F, H, S, d2, c, s, sig, radius, R0, qj, qbg, qba, mount,
                  sat_g, sat_a, rg, ra, rm, field, gate, lever, g, fix_gate, rw2, reacq_w,
                  reacq_a):
    """Re-filter entries ``j .. n - 1`` of the ring (module docstring) into the live state
    ``xn``, ``P``, ``c`` (in place); ``s``, ``sig``: the radius scale and its variance at
    the live state (used when ``j`` is the live entry). At entry ``j`` only its fixes from
    index ``first_fix`` on are applied (the earlier ones are in its stored posterior).
    ``F``, ``H``, ``S``, ``d2``: the filter's work arrays, left as the last step left
    them. An IMU frame whose gyro was re-acquired live (``reacquire``) is re-acquired
    again if its gyro fails the gate again (``reacq_w``, ``reacq_a``: the variances the
    covariance is opened by). Returns the live ``(s, sigma_s^2)``.
    """
    last = n - 1
    slot = (head + j) % depth
    if j < last:
        for i in range(xn.size):
            xn[i] = h_nom[slot, i]
        P[:, :] = h_P[slot]
        s = h_aug[slot, 0]
        sig = h_aug[slot, 1]
        for i in range(N_ERR):
            c[i] = h_aug[slot, 2 + i]
    R = R0 * s
    p_before = np.empty(2)
    gs = np.empty(3)
    acs = np.empty(3)
    ms = np.empty(3)
    h3 = np.empty(3)
    y3 = np.empty(3)
    z = np.empty(2)
    gb = np.empty(3)
    ab = np.empty(3)
    Si = np.empty((3, 3))
    PHt = np.empty((N_ERR, 3))
    K = np.empty((N_ERR, 3))
    dx = np.empty(N_ERR)
    A = np.empty((N_ERR, N_ERR))
    blk = np.empty(2)
    for k in range(j, n):
        slot = (head + k) % depth
        if k > j:
            p_before[0] = xn[16]
            p_before[1] = xn[17]
            dt = h_dt[slot]
            Rm = transition_kernel(xn, dt, R, F)
            _fpft(F, P, A)
            process_noise_kernel(P, dt, R, qj, qbg, qba, Rm)
            if radius:
                aug_predict(xn, p_before, P, F, c, s, sig)
                sig += rw2 * dt
            for i in range(h_nimu[slot]):
                for q in range(3):
                    gs[q] = h_imu[slot, i, q]
                    acs[q] = h_imu[slot, i, 3 + q]
                blk[0] = sig
                blk[1] = 0.0
                st = _imu_frame(xn, P, gs, acs, mount, sat_g, sat_a, rg, ra, gate, lever, R, g,
                                H, S, d2, gb, ab, h3, y3, Si, PHt, K, dx, c, blk, radius)
                if h_imu[slot, i, 10] != 0.0 and st & ST_GYRO_GATED:
                    # ``reacquire.gyro_reacquire_kernel`` with the loop update
                    for q in range(3):
                        P[3 + q, 3 + q] += reacq_w
                        P[6 + q, 6 + q] += reacq_a
                    gyro_model(xn, h3, H)
                    for q in range(3):
                        y3[q] = gb[q] - h3[q]
                    # the live block leaves a re-acquired gyro out (fix._imu_status)
                    d2[0] = _update3(xn, P, y3, H, rg, gate, S, Si, PHt, K, dx, c, blk, False)
                if radius:
                    sig = max(blk[0], 0.0)
                    s = min(max(s + blk[1], SCALE_MIN), SCALE_MAX)
                    R = R0 * s
                if h_imu[slot, i, 9] != 0.0:
                    for q in range(3):
                        ms[q] = h_imu[slot, i, 6 + q]
                    mag_model(xn, field, h3, H)
                    for q in range(3):
                        y3[q] = (mount[q, 0] * ms[0] + mount[q, 1] * ms[1] + mount[q, 2] * ms[2]
                                 - h3[q])
                    _update3(xn, P, y3, H, rm, gate, S, Si, PHt, K, dx, c, blk, False)
        f0 = first_fix if k == j else 0
        for i in range(f0, h_nfix[slot]):
            z[0] = h_fix[slot, i, 0]
            z[1] = h_fix[slot, i, 1]
            d2f, sig_new, ds = fix_update(xn, P, c, sig, R0 * s, z, h_fix[slot, i, 2],
                                          h_fix[slot, i, 3], fix_gate)
            if d2f <= fix_gate:
                sig = sig_new
                if radius:
                    s = min(max(s + ds, SCALE_MIN), SCALE_MAX)
                    R = R0 * s
        if k < last:
            for i in range(xn.size):
                h_nom[slot, i] = xn[i]
            h_P[slot] = P
            h_aug[slot, 0] = s
            h_aug[slot, 1] = sig
            for i in range(N_ERR):
                h_aug[slot, 2 + i] = c[i]
    return s, sig
