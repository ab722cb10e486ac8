"""numba kernels of the ball robot law (firmware_py.control.ball_robot): a tilt cascade.

The paper's ball law (eqs. 23-41) makes the shell rate ``omega`` the output of one
backstepping step driven directly by the pendulum torque, and leaves the pendulum as
un-stabilised zero dynamics. This law keeps the paper's two backstepping steps and its FAT
terms for the two *position* outputs and adds a third step in which the pendulum tilt is the
virtual input that produces the shell's rolling acceleration (docs/ball-robot.md):

Step 1 (kinematics, eq. 30 restricted to the position rows of eq. 1)::

    e_p = p_r - p,   p' = A_p omega_xy,   A_p = R [[0, 1], [-1, 0]]
    v_d = p_r' + K_p e_p + ahat^T phi(t),      omega_d = A_p^-1 v_d
    ahat' = g_a (phi e_p^T - sigma ahat)                                  (28 + sigma-mod)
    (each basis function's row of ahat projected onto |.| <= bound_pos, of dhat onto bound)

Step 2 (shell rate, eqs. 31-41 with the tilt as input)::

    e_w = omega_d - omega_xy
    alpha = omega_d' + A_p^T e_p + K_w e_w + dhat^T phi(t)                (41, tau* -> alpha)
    dhat' = g_d (phi e_w^T - sigma dhat)                                  (39 + sigma-mod)

Integral action (``[law] integral = true``: without adaptation the non-adaptive ``integral``
baseline, with it the ``adaptive_integral`` variant; zero gains otherwise, so the other
variants compute exactly what they did without it)::

    v_d   += xi_p,   xi_p' = k_ip e_p          (omega_d' gets its analytic k_ip e_p)
    alpha += xi_w,   xi_w' = k_iw e_w
    (conditional integration as for ahat/dhat; |xi_p| <= bound_pos, |xi_w| <= bound)

Without adaptation, with ``e_p' = -K_p e_p + A_p e_w + d_p - xi_p``, ``e_w' = -A_p^T e_p -
K_w e_w + d_w - xi_w`` for constant unknowns ``d_p, d_w`` and ``V = |e_p|^2/2 + |e_w|^2/2 +
|d_p - xi_p|^2/(2 k_ip) + |d_w - xi_w|^2/(2 k_iw)``: ``V' = -K_p |e_p|^2 - K_w |e_w|^2`` (the
FAT update with the single basis function ``phi = 1`` and no leakage, docs/control.md).

With adaptation as well, the unknowns are split ``d_p(t) = a^T phi(t) + c_p``, ``d_w(t) =
d^T phi(t) + c_w`` (any split: the constant may sit in the basis's constant function, in the
integral or in both), so ``e_p' = -K_p e_p + A_p e_w + (a - ahat)^T phi + c_p - xi_p``, and
likewise for ``e_w``. The Lyapunov function of the two steps (eqs. 28, 39) plus the integral
terms, ``V = |e_p|^2/2 + |e_w|^2/2 + |a - ahat|^2/(2 g_a) + |d - dhat|^2/(2 g_d) + |c_p -
xi_p|^2/(2 k_ip) + |c_w - xi_w|^2/(2 k_iw)``, has, the cross terms cancelling as above,
``V' = -K_p |e_p|^2 - K_w |e_w|^2 + sigma tr((a - ahat)^T ahat) + sigma tr((d - dhat)^T dhat)``;
``sigma = 0`` gives ``V' <= 0`` and ``e -> 0``, ``sigma > 0`` the usual uniform ultimate bound
of the sigma-modification (the integral states bounded by their projection). At rest on a
constant ``d``, ``dhat'`` = 0 needs ``dhat = 0`` under the leakage: the integral takes the
constant and the leakage's steady error goes.

Learnt-frequency component (``[law.frequency] enabled``; off: the basis above only, the
same arithmetic as without it). Each shell-rate axis ``c`` (1, 2) gets its own frequency
estimate ``w_c`` (the SOGI-FLL of firmware_py.control.frequency, with its bounds, freezing,
guard and rate-limited, phase-integrated basis frequency ``w_b,c``, ``theta_c' = w_b,c``) and
two more basis functions, faded in by a gate ``g_c`` in [0, 1]::

    phi_L,c = g_c (cos theta_c, sin theta_c)                        (basis.fourier_phase_eval)
    phi_L,c' = g_c' (cos, sin) + g_c w_b,c (-sin theta_c, cos theta_c)
    g_c' = +1/T_g while the estimator c is locked, -1/T_g while not (T_g = guard_window_s)

The dhat column of axis c (eq. 39) and the ahat column fed by it (eq. 28: ``p_1' = R w_2``,
``p_2' = -R w_1``, so ahat's column 1 takes axis 2's estimate and column 2 axis 1's) take
``[phi(t), phi_L,c]``: ``V`` above is unchanged with the per-column basis (each column's
cross term cancels with its own regressor), so the stability argument is the same with a
time-varying, bounded, differentiable basis. Unlocked, ``g_c -> 0``: the learnt rows leave
the law and their weights only leak (the fallback is the fixed basis itself). The estimator
listens (``signal``) to ``e_w,c``, to the position error the axis moves (``e_2`` for axis 1,
``e_1`` for axis 2), or to the lumped disturbance of the shell rows of eq. (2)::

    omega'_model = -(H_oo^-1 H_op q''_model + H_oo^-1 h_o)_xy,  q''_model = M^-1 (tau + b)
    d_c,k = (omega_c,k-1 + h omega'_model,c,k-1 - omega_c,k) / h          (h the period)

what the shell's rate did in the last period short of what the model and the applied torque
explain; it contains the FAT's compensation (the applied torque is subtracted), so it does
not fade as the cancellation converges (the hoop law's ``disturbance`` signal, in the shell
rows). Before the SOGI the signal passes two first-order washouts ``(s / (s + w_c))^2``,
``w_c = w_min`` (bilinear): the ball's deficit carries a constant (a slope, a torque offset)
and the reference period's rolling resistance, and the SOGI's quadrature output ``q`` has
the DC gain ``k``, so an offset in ``u`` biases the FLL (``eps q`` averages to non-zero) and
drove the estimate to its bound in a first trial; the washouts take the constant out and
the reference period's component down by ``(w_r / w_c)^2``. The estimators run only with
adaptation on.

Step 3 (tilt inversion and joint loop)::

    shell rows of eq. (2), quasi-static:  H_oo,xy alpha + h_o,xy(q, q') = 0
    h_o,xy = h_o,rest + m_p g l (sin q2, sin q1 cos q2)   ->  q_d (tilt limited)
    q_c, q_c', q_c'' = second-order command filter of q_d (rate and travel limited)
    q'' = M^-1 (tau + b),  M = H_pp - H_po H_oo^-1 H_op,  b = H_po H_oo^-1 h_o - h_p  (21a)
    tau = M (q_c'' + k_d (q_c' - q') + k_q (q_c - q)) - b,  then slew and magnitude limits.

The kernel uses only the position rows of the reference row; :func:`ball_robot_step`
evaluates them from the reference's data (the circle and the lemniscate in closed form, other
paths from a table of polynomial pieces, firmware_py.control.paths), so the law has no time
horizon.

Law state ``z`` (``Z_*`` offsets): ``[init, qc(2), qcd(2), tau_prev(2), ahat(nb*2),
dhat(nb*2), xi_p(2), xi_w(2)]`` (``xi`` at :func:`z_integral`); ``ahat``/``dhat`` rows are
basis functions, columns the two axes. With the learnt component ``nb`` counts its two rows
(:func:`n_learnt_rows`) and the state ends with :data:`N_LEARNT` entries at
:func:`z_learnt`: ``FREQ_STATE`` of axis 1, of axis 2, the prediction ``omega_c + h
omega'_model,c`` (2), its validity (1) and the gates ``g_1, g_2``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from firmware_py.control.ball_robot_learnt_kernels import learn_frequencies, learnt_rows
from firmware_py.control.basis import basis_eval
from firmware_py.control.blocks import guard_sigma, limit_torque, project_norm
from firmware_py.control.frequency import FREQ_DIAG, N_FREQ
from firmware_py.control.interface import FAULT_NONE, FAULT_NONFINITE, FAULT_SINGULAR_GAIN
from firmware_py.control.linalg import inv3, sigma_min_3x2, sigma_min_sym2
from firmware_py.control.path_kernels import circle_position_eval, reference_position_eval
from firmware_py.model.ball import BP_G, BP_L, BP_MP, BP_R, ball_terms_into

__all__ = [
    "BALL_ROBOT_DIAG", "Z_INIT", "Z_QC", "Z_QCD", "Z_TAU", "Z_ADAPT", "z_size", "z_integral",
    "sigma_min_2x2", "circle_position_eval", "reference_position_eval", "ball_robot_kernel",
    "ball_robot_step",
    "GI_KP", "GI_KW", "GI_WF", "GI_ZETA", "GI_KQ", "GI_KD", "GI_TILT", "GI_QMAX", "GI_DQMAX",
    "GI_GA", "GI_GD", "GI_SIGMA", "GI_BOUND", "GI_TAUMAX", "GI_TAURATE", "GI_SGUARD",
    "GI_MGUARD", "GI_BOUND_POS", "GI_KIP", "GI_KIW", "N_GAINS",
    "LEARNT_DIAG", "N_LEARNT", "N_LEARNT_ROWS", "z_learnt",
]

BALL_ROBOT_DIAG = (
    "fault", "sigma_min", "sigma_M", "sigma_H", "e_u", "e_v", "e_w1", "e_w2",
    "q1_d", "q2_d", "q1_c", "q2_c", "tilt_d", "alpha1", "alpha2", "saturated",
    "norm_ahat", "norm_dhat",
)

Z_INIT, Z_QC, Z_QCD, Z_TAU, Z_ADAPT = 0, 1, 3, 5, 7

#: the learnt-frequency component: two basis rows (cos, sin of each axis' phase), and the
#: state after the integral: FREQ_STATE x 2, prediction (2), its validity, gates (2), the
#: washout's memory (3 per axis)
N_LEARNT_ROWS = 2
N_LEARNT = 2 * N_FREQ + 11
#: diagnostics appended with the learnt component: FREQ_DIAG of axis 1, then of axis 2, gates
LEARNT_DIAG = tuple(f"{n}_{c}" for c in (1, 2) for n in FREQ_DIAG) + ("gate_1", "gate_2")

# packed gain vector (one float64 array so one numba specialisation serves every config)
(GI_KP, GI_KW, GI_WF, GI_ZETA, GI_KQ, GI_KD, GI_TILT, GI_QMAX, GI_DQMAX, GI_GA, GI_GD,
 GI_SIGMA, GI_BOUND, GI_TAUMAX, GI_TAURATE, GI_SGUARD, GI_MGUARD, GI_BOUND_POS,
 GI_KIP, GI_KIW) = range(20)
N_GAINS = 20


def z_integral(nb: int) -> int:
    """Offset of the integral states ``xi_p (2), xi_w (2)`` for ``nb`` basis functions."""
    return Z_ADAPT + 4 * nb


def z_size(nb: int) -> int:
    """Length of the law state for ``nb`` basis functions (without the learnt component's
    estimator states, :data:`N_LEARNT` more)."""
    return Z_ADAPT + 4 * nb + 4


def z_learnt(nb: int) -> int:
    """Offset of the learnt component's estimator states for ``nb`` rows (its own included)."""
    return Z_ADAPT + 4 * nb + 4


@njit(cache=True)
def sigma_min_2x2(a: float, b: float, c: float, d: float) -> float:
    """Smallest singular value of the general ``[[a, b], [c, d]]`` (closed form of ``G^T G``)."""
    return sigma_min_sym2(a * a + c * c, a * b + c * d, b * b + d * d)


@njit(cache=True)
def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else (hi if x > hi else x)


@njit(cache=True)
def ball_robot_kernel(t: float, meas: np.ndarray, ref: np.ndarray, z: np.ndarray,
                      pv: np.ndarray, gv: np.ndarray, bkind: int, border: int, nb: int,
                      bparam: float, adaptive: bool, dt: float, fe: bool, fp: np.ndarray,
                      fsig: int, tau_out: np.ndarray, z_out: np.ndarray,
                      diag: np.ndarray) -> None:
    """One sampled period of the tilt cascade (module docstring): tau (2,), z_out, diag.

    meas (12,), ref (15,) as in docs/api-control.md; pv (7,) model parameters; gv packed
    gains (``GI_*``); ``z`` is not modified. On a fault: zero torque, ``z_out = z``.
    ``nb``: the fixed basis' size; ``fe``: the learnt-frequency component (module docstring)
    with estimator parameters ``fp`` (frequency.freq_params, then the gate rate ``1/T_g``)
    on signal ``fsig``
    (frequency.SIGNAL_CODES: 0 ``e_w``, 1 ``e``, 2 ``disturbance``).
    """
    R, mp, l, g = pv[BP_R], pv[BP_MP], pv[BP_L], pv[BP_G]
    mgl = mp * g * l
    for k in range(z.shape[0]):
        z_out[k] = z[k]
    for k in range(diag.shape[0]):
        diag[k] = 0.0
    q1, q2, dq1, dq2 = meas[8], meas[9], meas[10], meas[11]
    w1, w2 = meas[5], meas[6]
    # filter memory starts at the measured pendulum state (no jump at switch-on)
    if z[Z_INIT] == 0.0:
        qc1, qc2, qcd1, qcd2 = q1, q2, dq1, dq2
    else:
        qc1, qc2, qcd1, qcd2 = z[Z_QC], z[Z_QC + 1], z[Z_QCD], z[Z_QCD + 1]
    nf = nb                                          # the fixed basis' size
    if fe:
        nb = nf + N_LEARNT_ROWS
    # phi[:, c], dphi[:, c]: the basis of shell-rate axis c (the same column twice without
    # the learnt component)
    phi0 = np.empty(nf)
    dphi0 = np.empty(nf)
    basis_eval(bkind, border, bparam, t, phi0, dphi0)
    phi = np.empty((nb, 2))
    dphi = np.empty((nb, 2))
    for i in range(nf):
        phi[i, 0] = phi0[i]
        phi[i, 1] = phi0[i]
        dphi[i, 0] = dphi0[i]
        dphi[i, 1] = dphi0[i]
    il = Z_ADAPT + 4 * nb + 4                        # learnt component's states (z_learnt)
    if fe:
        learnt_rows(z, il, nf, fp, phi, dphi)
    ia = Z_ADAPT
    idh = Z_ADAPT + 2 * nb
    ii = Z_ADAPT + 4 * nb                            # xi_p (2), xi_w (2)
    kip, kiw = gv[GI_KIP], gv[GI_KIW]
    # ---- step 1: position kinematics (eq. 30 on the rows u_b, v_b of eq. 1)
    e1, e2 = ref[0] - meas[0], ref[1] - meas[1]
    pd1, pd2 = R * w2, -R * w1                      # p' = A_p omega (measured, eq. 1)
    ga = gv[GI_GA] if adaptive else 0.0
    gd = gv[GI_GD] if adaptive else 0.0
    sig = gv[GI_SIGMA]
    fa1, fa2, dfa1, dfa2 = 0.0, 0.0, 0.0, 0.0
    for i in range(nb):
        a1, a2 = z[ia + 2 * i], z[ia + 2 * i + 1]
        pa1, pa2 = phi[i, 1], phi[i, 0]              # e_1 moves with w_2, e_2 with w_1
        ad1 = ga * (pa1 * e1 - sig * a1)
        ad2 = ga * (pa2 * e2 - sig * a2)
        fa1 += a1 * pa1
        fa2 += a2 * pa2
        dfa1 += ad1 * pa1 + a1 * dphi[i, 1]         # d/dt (ahat^T phi), analytic
        dfa2 += ad2 * pa2 + a2 * dphi[i, 0]
    kp = gv[GI_KP]
    v1 = ref[5] + kp * e1 + fa1
    v2 = ref[6] + kp * e2 + fa2
    a1d = ref[10] + kp * (ref[5] - pd1) + dfa1
    a2d = ref[11] + kp * (ref[6] - pd2) + dfa2
    if kip != 0.0 or kiw != 0.0:                     # integral action (module docstring)
        v1 += z[ii]
        v2 += z[ii + 1]
        a1d += kip * e1
        a2d += kip * e2
    wd1, wd2 = -v2 / R, v1 / R                       # omega_d = A_p^-1 v_d
    dwd1, dwd2 = -a2d / R, a1d / R
    # ---- step 2: shell rate -> desired shell angular acceleration alpha
    ew1, ew2 = wd1 - w1, wd2 - w2
    fd1, fd2 = 0.0, 0.0
    for i in range(nb):
        fd1 += z[idh + 2 * i] * phi[i, 0]
        fd2 += z[idh + 2 * i + 1] * phi[i, 1]
    kw = gv[GI_KW]
    al1 = dwd1 - R * e2 + kw * ew1 + fd1             # A_p^T e_p = R (-e2, e1)
    al2 = dwd2 + R * e1 + kw * ew2 + fd2
    if kip != 0.0 or kiw != 0.0:
        al1 += z[ii + 2]
        al2 += z[ii + 3]
    # ---- step 3: model terms of eq. (2), joint-space gain M and the paper's gain H
    W = np.empty((5, 6))
    ball_terms_into(q1, q2, dq1, dq2, pv, W)
    Hi = np.empty((3, 3))
    det = inv3(W[0:3, 0:3], Hi)
    X = np.empty((3, 3))                              # H_oo^-1 [H_op | h_o]
    for r in range(3):
        for k in range(3):
            X[r, k] = Hi[r, 0] * W[0, 3 + k] + Hi[r, 1] * W[1, 3 + k] + Hi[r, 2] * W[2, 3 + k]
    M00 = W[3, 3] - (W[3, 0] * X[0, 0] + W[3, 1] * X[1, 0] + W[3, 2] * X[2, 0])
    M01 = W[3, 4] - (W[3, 0] * X[0, 1] + W[3, 1] * X[1, 1] + W[3, 2] * X[2, 1])
    M10 = W[4, 3] - (W[4, 0] * X[0, 0] + W[4, 1] * X[1, 0] + W[4, 2] * X[2, 0])
    M11 = W[4, 4] - (W[4, 0] * X[0, 1] + W[4, 1] * X[1, 1] + W[4, 2] * X[2, 1])
    b1 = W[3, 0] * X[0, 2] + W[3, 1] * X[1, 2] + W[3, 2] * X[2, 2] - W[3, 5]
    b2 = W[4, 0] * X[0, 2] + W[4, 1] * X[1, 2] + W[4, 2] * X[2, 2] - W[4, 5]
    sM = sigma_min_2x2(M00, M01, M10, M11)
    detM = M00 * M11 - M01 * M10
    # tilt -> shell acceleration Jacobian G = m_p g l H_oo,xy^-1 d(s2, s1 c2)/dq (the cascade gain)
    c1, s1, c2, s2 = math.cos(q1), math.sin(q1), math.cos(q2), math.sin(q2)
    h00, h01, h10, h11 = W[0, 0], W[0, 1], W[1, 0], W[1, 1]
    dxy = h00 * h11 - h01 * h10
    j00, j01, j10, j11 = 0.0, c2, c1 * c2, -s1 * s2
    ih00, ih01, ih10, ih11 = h11 / dxy, -h01 / dxy, -h10 / dxy, h00 / dxy
    G00 = mgl * (ih00 * j00 + ih01 * j10)
    G01 = mgl * (ih00 * j01 + ih01 * j11)
    G10 = mgl * (ih10 * j00 + ih11 * j10)
    G11 = mgl * (ih10 * j01 + ih11 * j11)
    sG = sigma_min_2x2(G00, G01, G10, G11)
    # the paper's gain H = H_oo^-1 H_op M^-1 (3x2), reported only
    H = np.empty((3, 2))
    if detM != 0.0:
        for r in range(3):
            H[r, 0] = (X[r, 0] * M11 - X[r, 1] * M10) / detM
            H[r, 1] = (-X[r, 0] * M01 + X[r, 1] * M00) / detM
    else:
        H[:, :] = 0.0
    diag[1] = sG
    diag[2] = sM
    diag[3] = sigma_min_3x2(H)
    diag[4], diag[5], diag[6], diag[7] = e1, e2, ew1, ew2
    diag[13], diag[14] = al1, al2
    fault = guard_sigma(sG, gv[GI_SGUARD])
    if fault == FAULT_NONE:
        fault = guard_sigma(sM, gv[GI_MGUARD])
    if fault == FAULT_NONE and not (det != 0.0 and math.isfinite(det)):
        fault = FAULT_SINGULAR_GAIN
    if fault != FAULT_NONE:
        diag[0] = fault
        tau_out[0] = 0.0
        tau_out[1] = 0.0
        return
    # quasi-static inversion of the shell rows: gravity moment that yields alpha
    hr1 = W[0, 5] - mgl * s2                          # h_o without its gravity part
    hr2 = W[1, 5] - mgl * s1 * c2
    y1 = -(h00 * al1 + h01 * al2 + hr1) / mgl         # = sin q2_d
    y2 = -(h10 * al1 + h11 * al2 + hr2) / mgl         # = sin q1_d cos q2_d
    ny = math.sqrt(y1 * y1 + y2 * y2)
    smax = math.sin(gv[GI_TILT])
    sat = 0.0
    if ny > smax:
        y1 *= smax / ny
        y2 *= smax / ny
        sat = 1.0
    q2d = math.asin(_clip(y1, -1.0, 1.0))
    q1d = math.asin(_clip(y2 / math.cos(q2d), -1.0, 1.0))
    qmax = gv[GI_QMAX]
    q1d = _clip(q1d, -qmax, qmax)
    q2d = _clip(q2d, -qmax, qmax)
    # second-order command filter (Farrell-style command-filtered backstepping)
    wf, zf, dqmax = gv[GI_WF], gv[GI_ZETA], gv[GI_DQMAX]
    qcdd1 = wf * wf * (q1d - qc1) - 2.0 * zf * wf * qcd1
    qcdd2 = wf * wf * (q2d - qc2) - 2.0 * zf * wf * qcd2
    nqcd1 = _clip(qcd1 + dt * qcdd1, -dqmax, dqmax)
    nqcd2 = _clip(qcd2 + dt * qcdd2, -dqmax, dqmax)
    qcdd1 = (nqcd1 - qcd1) / dt
    qcdd2 = (nqcd2 - qcd2) / dt
    nqc1 = _clip(qc1 + dt * nqcd1, -qmax, qmax)
    nqc2 = _clip(qc2 + dt * nqcd2, -qmax, qmax)
    # joint loop: computed torque on (21a) with PD on the filtered tilt command
    kq, kd = gv[GI_KQ], gv[GI_KD]
    u1 = qcdd1 + kd * (nqcd1 - dq1) + kq * (nqc1 - q1)
    u2 = qcdd2 + kd * (nqcd2 - dq2) + kq * (nqc2 - q2)
    t1 = M00 * u1 + M01 * u2 - b1
    t2 = M10 * u1 + M11 * u2 - b2
    # slew then magnitude limit (what the motor controller can follow)
    tau = np.array([t1, t2])
    if limit_torque(tau, z[Z_TAU:Z_TAU + 2], gv[GI_TAUMAX], gv[GI_TAURATE], dt):
        sat += 2.0
    r1, r2 = tau[0], tau[1]
    if not (math.isfinite(r1) and math.isfinite(r2) and math.isfinite(al1 + al2)):
        diag[0] = FAULT_NONFINITE
        tau_out[0] = 0.0
        tau_out[1] = 0.0
        return
    tau_out[0], tau_out[1] = r1, r2
    # ---- state update: filter, held torque, FAT parameters
    z_out[Z_INIT] = 1.0
    z_out[Z_QC], z_out[Z_QC + 1] = nqc1, nqc2
    z_out[Z_QCD], z_out[Z_QCD + 1] = nqcd1, nqcd2
    z_out[Z_TAU], z_out[Z_TAU + 1] = r1, r2
    # conditional integration: no update while the tilt or torque is saturated (the error a
    # saturated input cannot remove is not integrated); omega_d' above used the free rate
    gdx = gd if sat == 0.0 else 0.0
    gax = ga if sat == 0.0 else 0.0
    bound = gv[GI_BOUND]
    na, nd = 0.0, 0.0
    for i in range(nb):
        a1 = z[ia + 2 * i] + dt * gax * (phi[i, 1] * e1 - sig * z[ia + 2 * i])
        a2 = z[ia + 2 * i + 1] + dt * gax * (phi[i, 0] * e2 - sig * z[ia + 2 * i + 1])
        d1 = z[idh + 2 * i] + dt * gdx * (phi[i, 0] * ew1 - sig * z[idh + 2 * i])
        d2 = z[idh + 2 * i + 1] + dt * gdx * (phi[i, 1] * ew2 - sig * z[idh + 2 * i + 1])
        z_out[ia + 2 * i], z_out[ia + 2 * i + 1] = a1, a2
        z_out[idh + 2 * i], z_out[idh + 2 * i + 1] = d1, d2
        # projection: each basis function's 2-vector stays inside the ball |.| <= bound
        project_norm(z_out[ia + 2 * i:ia + 2 * i + 2], gv[GI_BOUND_POS])
        project_norm(z_out[idh + 2 * i:idh + 2 * i + 2], bound)
        a1, a2 = z_out[ia + 2 * i], z_out[ia + 2 * i + 1]
        d1, d2 = z_out[idh + 2 * i], z_out[idh + 2 * i + 1]
        na += a1 * a1 + a2 * a2
        nd += d1 * d1 + d2 * d2
    if (kip != 0.0 or kiw != 0.0) and sat == 0.0:
        z_out[ii] = z[ii] + dt * kip * e1
        z_out[ii + 1] = z[ii + 1] + dt * kip * e2
        z_out[ii + 2] = z[ii + 2] + dt * kiw * ew1
        z_out[ii + 3] = z[ii + 3] + dt * kiw * ew2
        project_norm(z_out[ii:ii + 2], gv[GI_BOUND_POS])
        project_norm(z_out[ii + 2:ii + 4], bound)
    diag[8], diag[9], diag[10], diag[11] = q1d, q2d, nqc1, nqc2
    diag[12] = math.asin(min(ny, smax))
    diag[15] = sat
    diag[16], diag[17] = math.sqrt(na), math.sqrt(nd)
    if fe:
        # the model's shell acceleration under the applied torque (module docstring)
        c1_ = r1 + b1
        c2_ = r2 + b2
        qdd1 = (M11 * c1_ - M01 * c2_) / detM
        qdd2 = (-M10 * c1_ + M00 * c2_) / detM
        am1 = -(X[0, 0] * qdd1 + X[0, 1] * qdd2 + X[0, 2])
        am2 = -(X[1, 0] * qdd1 + X[1, 1] * qdd2 + X[1, 2])
        learn_frequencies(z, z_out, il, w1, w2, am1, am2, ew1, ew2, e1, e2, adaptive, fp,
                           fsig, dt, diag)


@njit(cache=True)
def ball_robot_step(t: float, meas: np.ndarray, z: np.ndarray, pv: np.ndarray,
                    gv: np.ndarray, bkind: int, border: int, nb: int, bparam: float,
                    adaptive: bool, dt: float, fe: bool, fp: np.ndarray, fsig: int, rkind: int,
                    rp: np.ndarray, rtab: np.ndarray, tau_out: np.ndarray, z_out: np.ndarray,
                    diag: np.ndarray) -> None:
    """Position reference at ``t`` (:func:`reference_position_eval`, exact, no horizon)
    plus :func:`ball_robot_kernel`, with no Python in between."""
    ref = np.empty(15)
    reference_position_eval(t, rkind, rp, rtab, ref)
    ball_robot_kernel(t, meas, ref, z, pv, gv, bkind, border, nb, bparam, adaptive, dt, fe, fp,
                      fsig, tau_out, z_out, diag)
