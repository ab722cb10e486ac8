"""The compiled re-filtering of the position-fix fusion (``fix.PositionFixFilter``).

:func:`replay_kernel` re-runs the stored periods of a :class:`~firmware_py.estimation.
fix_history.History` from entry ``j`` to the live one in one call: per period the
propagation (``kernels.predict_kernel``, eq. (1) for the position), the radius-scale
block's propagation, each stored IMU frame (``kernels.imu_frame_kernel`` and the block's
share, ``fix_kernels.aug_imu_update``), the optional magnetometer update, then the
period's fixes (``fix_kernels.fix_update``), saving every posterior but the live one.
These are the steps, in the same order and with the same kernels, of the Python loop
``PositionFixFilter._refilter_python``; tests/estimation/test_fix_replay.py holds the two
equal. Why: the Python loop costs 40-90 us of interpreter per stored period, 20-40
periods per fix at 40-80 ms latency, against a 2 ms control period.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from firmware_py.estimation.fix_kernels import aug_imu_update, aug_predict, fix_update
from firmware_py.estimation.kernels import (
    N_ERR,
    ST_GYRO_GATED,
    imu_frame_kernel,
    mag_model,
    predict_kernel,
    update3,
)
from firmware_py.estimation.reacquire import gyro_reacquire_kernel

__all__ = ["replay_kernel", "SCALE_MIN", "SCALE_MAX"]

#: Clamp of the radius scale ``s`` (a diverging scale must not invert the position).
SCALE_MIN = 0.5
SCALE_MAX = 2.0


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
    xb = xn
    Pb = P
    for k in range(j, n):
        slot = (head + k) % depth
        if k > j:
            p_before[0] = xn[16]
            p_before[1] = xn[17]
            dt = h_dt[slot]
            predict_kernel(xn, P, dt, R, qj, qbg, qba, F)
            if radius:
                aug_predict(xn, p_before, P, F, c, s, sig)
                sig += rw2 * dt
            for i in range(h_nimu[slot]):
                for q in range(3):
                    gs[q] = h_imu[slot, i, q]
                    acs[q] = h_imu[slot, i, 3 + q]
                if radius:
                    xb = xn.copy()
                    Pb = P.copy()
                st = imu_frame_kernel(xn, P, gs, acs, mount, sat_g, sat_a, rg, ra, gate, lever,
                                      R, g, H, S, d2)
                if h_imu[slot, i, 10] != 0.0 and st & ST_GYRO_GATED:
                    gyro_reacquire_kernel(xn, P, np.dot(mount, gs), rg, gate, reacq_w, reacq_a,
                                          H, S, d2)
                if radius:
                    sig, ds = aug_imu_update(xb, Pb, c, sig, np.dot(mount, gs),
                                             np.dot(mount, acs), st, rg, ra, lever, R, g)
                    s = min(max(s + ds, SCALE_MIN), SCALE_MAX)
                    R = R0 * s
                if h_imu[slot, i, 9] != 0.0:
                    for q in range(3):
                        ms[q] = h_imu[slot, i, 6 + q]
                    mag_model(xn, field, h3, H)
                    mb = np.dot(mount, ms)
                    for q in range(3):
                        y3[q] = mb[q] - h3[q]
                    update3(xn, P, y3, H, rm, gate, S)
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
