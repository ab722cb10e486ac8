"""numba kernels of the ball robot law's learnt-frequency pair (docs/control.md, "The ball
robot's learnt frequency"; the equations in :mod:`firmware_py.control.ball_robot_kernels`):
the basis rows ``phi_L,c = g_c (cos theta_c, sin theta_c)`` from each axis' estimator and
gate, the gate's rate, and one period of the estimators fed with the unexplained shell
acceleration after two washouts."""

from __future__ import annotations

import numpy as np
from numba import njit

from firmware_py.control.basis import fourier_phase_eval
from firmware_py.control.frequency import N_FREQ, freq_step

__all__ = ["gate_rate", "learn_frequencies", "learnt_rows"]


@njit(cache=True)
def learnt_rows(z: np.ndarray, il: int, nf: int, fp: np.ndarray, phi: np.ndarray,
                 dphi: np.ndarray) -> None:
    """Rows ``nf, nf + 1`` of ``phi``, ``dphi`` (column c: axis c) from the estimators'
    phase ``theta_c`` and basis frequency ``w_b,c`` and the gate ``g_c`` (module docstring:
    ``phi_L,c = g_c (cos theta_c, sin theta_c)``)."""
    rate = fp[9]                                     # 1 / T_g
    tmp = np.empty(3)
    dtmp = np.empty(3)
    for c in range(2):
        o = il + c * N_FREQ
        g = z[il + 2 * N_FREQ + 3 + c]
        gd = gate_rate(z[o + 6], g, rate)
        fourier_phase_eval(1, z[o + 8], z[o + 7], tmp, dtmp)
        phi[nf, c] = g * tmp[1]
        phi[nf + 1, c] = g * tmp[2]
        dphi[nf, c] = gd * tmp[1] + g * dtmp[1]
        dphi[nf + 1, c] = gd * tmp[2] + g * dtmp[2]


@njit(cache=True)
def gate_rate(locked: float, g: float, rate: float) -> float:
    """``g'``: ``+rate`` while locked and below 1, ``-rate`` while unlocked and above 0."""
    if locked > 0.5:
        return rate if g < 1.0 else 0.0
    return -rate if g > 0.0 else 0.0


@njit(cache=True)
def learn_frequencies(z: np.ndarray, z_out: np.ndarray, il: int, w1: float, w2: float,
                       am1: float, am2: float, ew1: float, ew2: float, e1: float, e2: float,
                       adaptive: bool, fp: np.ndarray, fsig: int, dt: float,
                       diag: np.ndarray) -> None:
    """The estimators' period (module docstring): the prediction for the next period is
    stored, each axis' signal fed to its SOGI-FLL, the gates moved; diag from index 18."""
    ip = il + 2 * N_FREQ
    valid = z[ip + 2] > 0.5
    ih = ip + 5                                      # washout memory: x1, y1, y2 per axis
    c1 = 2.0 / (2.0 + fp[10] * dt)                   # bilinear s / (s + w_c)
    c2 = (2.0 - fp[10] * dt) / (2.0 + fp[10] * dt)
    z_out[ip] = w1 + dt * am1
    z_out[ip + 1] = w2 + dt * am2
    z_out[ip + 2] = 1.0
    if not adaptive:
        return
    rate = fp[9]                                     # 1 / T_g
    for c in range(2):
        if fsig == 0:
            u = ew1 if c == 0 else ew2
        elif fsig == 1:
            u = e2 if c == 0 else e1
        elif valid:
            u = (z[ip + c] - (w1 if c == 0 else w2)) / dt
        else:
            u = 0.0
        # two first-order washouts s / (s + w_c) (module docstring); x2 = y1
        h = ih + 3 * c
        y1 = c1 * (u - z[h]) + c2 * z[h + 1]
        y2 = c1 * (y1 - z[h + 1]) + c2 * z[h + 2]
        z_out[h], z_out[h + 1], z_out[h + 2] = u, y1, y2
        u = y2
        o = il + c * N_FREQ
        g = z[ip + 3 + c]
        gd = gate_rate(z[o + 6], g, rate)
        amp = freq_step(z[o:o + N_FREQ], u, fp, dt, z_out[o:o + N_FREQ])
        z_out[ip + 3 + c] = min(max(g + dt * gd, 0.0), 1.0)
        d = 18 + 4 * c
        diag[d], diag[d + 1], diag[d + 2], diag[d + 3] = (z_out[o + 3], z_out[o + 7],
                                                          z_out[o + 6], amp)
    diag[26], diag[27] = z_out[ip + 3], z_out[ip + 4]
