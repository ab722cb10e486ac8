"""Ball-pendulum plant by Newton-Euler, its compiled kernels: the "true" robot the bench
integrates (:class:`hil_bench.plant.ball.BallPlant` steps them).

Derived independently of the controller's eq. (2) (firmware_py.model.ball): two
bodies, shell (mass m, isotropic central inertia Js) and pendulum (mass mp, isotropic
central inertia Jpc, mass centre at ``rho`` from the shell centre). Unknowns: shell
angular acceleration ``alpha`` (world), pendulum accelerations ``q''``, contact force
``F``, pivot force ``P`` (on the pendulum) and joint torque ``T`` (on the pendulum)::

    rolling          a_c = alpha x r,  r = (0, 0, R)
    pendulum force   mp (a_c + rho'') = P + mp g_vec
    shell force      m a_c = F - P + m g_vec
    pendulum moment  Jpc omega_p' = T - rho x P            (about its mass centre)
    shell moment     Js alpha = -r x F - T + tau_ext      (about its centre)
    joint            s_i . T = tau_i  (i = 1, 2)

with ``rho = Ry(q1) Rx(q2) (0, 0, -l)``, ``omega_p = S q'`` held in the world frame
(``S = [e_y, Ry(q1) e_x]``), ``rho'' = omega_p' x rho + omega_p x (omega_p x rho)``.
``F`` and ``P`` are eliminated by substitution and ``T`` by the shell moment, leaving
five equations that are affine in ``(alpha, q'')``; their matrix is built column by
column from the residual and solved. The component ``lambda = T . (s1 x s2)`` is the
constraint torque that keeps the pendulum from turning about its third axis; the
shell receives ``-T``, so with ``Jpc > 0`` this torque does work (docs/model.md).

State (13,) ``[u_b, v_b, qw, qx, qy, qz, w1, w2, w3, q1, q2, dq1, dq2]``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from firmware_py.model.params import BallParams
from hil_bench.plant.effects import disturbance_at

__all__ = [
    "BALL_STATE_SIZE",
    "IB_UB",
    "IB_VB",
    "IB_QUAT",
    "IB_OMEGA",
    "IB_Q",
    "IB_DQ",
    "ball_plant_params",
    "ball_plant_accel",
    "ball_plant_deriv",
    "ball_plant_rk4",
    "rk4_into",
    "ball_plant_energy",
    "energy_with_slip",
    "ball_plant_power",
]

BALL_STATE_SIZE = 13
IB_UB, IB_VB, IB_QUAT, IB_OMEGA, IB_Q, IB_DQ = 0, 1, 2, 6, 9, 11


def ball_plant_params(p: BallParams) -> np.ndarray:
    """Pack ``[m, mp, R, l, g, Js, Jpc]`` (float64[7])."""
    return np.array([p.m, p.mp, p.R, p.l, p.g, p.shell_inertia, p.Jpc], dtype=np.float64)


@njit(cache=True, error_model="numpy")
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True, error_model="numpy")
def _residual(geo, pv, al0, al1, al2, be0, be1, bias, tx0, tx1, tx2, tau1, tau2, out, col):
    """Newton-Euler residual (5) at accelerations (alpha, q''); written to out[:, col].

    ``bias`` = 1 includes velocity, gravity and torque terms, 0 gives the linear part.
    Returns ``T . n3`` (the constraint torque) for the evaluated point.
    """
    m, mp, R, g, Js, Jpc = pv[0], pv[1], pv[2], pv[4], pv[5], pv[6]
    rh0, rh1, rh2 = geo[0], geo[1], geo[2]
    s20, s22 = geo[3], geo[4]
    w0, w1, w2 = geo[5], geo[6], geo[7]
    c0, c2 = geo[8], geo[10]
    n0, n2 = geo[11], geo[12]
    # a_c = alpha x r
    ac0, ac1 = al1 * R, -al0 * R
    # omega_p' = s1 be0 + s2 be1 + bias * (ds2/dq1 q1' q2')
    wd0 = s20 * be1 + bias * c0
    wd1 = be0
    wd2 = s22 * be1 + bias * c2
    # rho'' = omega_p' x rho + omega_p x (omega_p x rho)
    r0, r1, r2 = _cross(wd0, wd1, wd2, rh0, rh1, rh2)
    if bias != 0.0:
        u0, u1, u2 = _cross(w0, w1, w2, rh0, rh1, rh2)
        v0, v1, v2 = _cross(w0, w1, w2, u0, u1, u2)
        r0 += v0
        r1 += v1
        r2 += v2
    gz = -g * bias
    # P = mp (a_c + rho'' - g_vec), F = m (a_c - g_vec) + P
    p0 = mp * (ac0 + r0)
    p1 = mp * (ac1 + r1)
    p2 = mp * (r2 - gz)
    f0 = m * ac0 + p0
    f1 = m * ac1 + p1
    # F_z = -m gz + p2 has no moment about the centre: r is vertical
    # T = Jpc omega_p' + rho x P
    x0, x1, x2 = _cross(rh0, rh1, rh2, p0, p1, p2)
    t0 = Jpc * wd0 + x0
    t1 = Jpc * wd1 + x1
    t2 = Jpc * wd2 + x2
    # shell moment: Js alpha + r x F + T - tau_ext = 0; r x F = (-R f1, R f0, 0)
    out[0, col] = Js * al0 - R * f1 + t0 - bias * tx0
    out[1, col] = Js * al1 + R * f0 + t1 - bias * tx1
    out[2, col] = Js * al2 + t2 - bias * tx2
    # joint: s1 . T = tau1, s2 . T = tau2
    out[3, col] = t1 - bias * tau1
    out[4, col] = s20 * t0 + s22 * t2 - bias * tau2
    return n0 * t0 + n2 * t2


@njit(cache=True, error_model="numpy")
def _accel_into(y, t, tau1, tau2, pv, ext, dist, M, geo, dacc, out):
    """``out[:] = [alpha + d_acc, q'', lambda]`` for state y. M (5,6), geo (13,), dacc (3,)."""
    l = pv[3]
    q1, q2, dq1, dq2 = y[9], y[10], y[11], y[12]
    om0, om1, om2 = y[6], y[7], y[8]
    c1, sn1 = math.cos(q1), math.sin(q1)
    c2, sn2 = math.cos(q2), math.sin(q2)
    # Ry(q1) Rx(q2) applied to (0, 0, -l): Rx gives (0, l sin q2, -l cos q2)
    a1, a2 = l * sn2, -l * c2
    geo[0] = sn1 * a2
    geo[1] = a1
    geo[2] = c1 * a2
    # s2 = Ry(q1) e_x
    geo[3] = c1
    geo[4] = -sn1
    geo[5] = c1 * dq2
    geo[6] = dq1
    geo[7] = -sn1 * dq2
    # d(s2)/dq1 q1' q2'
    geo[8] = -sn1 * dq1 * dq2
    geo[9] = 0.0
    geo[10] = -c1 * dq1 * dq2
    # n3 = s1 x s2 = e_y x (c1, 0, -sn1)
    geo[11] = -sn1
    geo[12] = -c1
    # external torque on the shell: constant + rolling resistance
    b, cc, eps = ext[6], ext[7], ext[8]
    wn = math.sqrt(om0 * om0 + om1 * om1 + om2 * om2 + eps * eps)
    k = b + cc / wn
    tx0 = ext[3] - k * om0
    tx1 = ext[4] - k * om1
    tx2 = ext[5] - k * om2
    _residual(geo, pv, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, tx0, tx1, tx2, tau1, tau2, M, 5)
    # columns of the linear part: the residual at unit accelerations without bias
    _residual(geo, pv, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, M, 0)
    _residual(geo, pv, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, M, 1)
    _residual(geo, pv, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, M, 2)
    _residual(geo, pv, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, M, 3)
    _residual(geo, pv, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, M, 4)
    for i in range(5):
        M[i, 5] = -M[i, 5]
    # Gaussian elimination with partial pivoting on [M | rhs]
    for c in range(5):
        piv = c
        best = abs(M[c, c])
        for r in range(c + 1, 5):
            if abs(M[r, c]) > best:
                best = abs(M[r, c])
                piv = r
        if piv != c:
            for j in range(c, 6):
                tmp = M[c, j]
                M[c, j] = M[piv, j]
                M[piv, j] = tmp
        for r in range(c + 1, 5):
            f = M[r, c] / M[c, c]
            for j in range(c + 1, 6):
                M[r, j] -= f * M[c, j]
    for i in range(4, -1, -1):
        acc = M[i, 5]
        for j in range(i + 1, 5):
            acc -= M[i, j] * out[j]
        out[i] = acc / M[i, i]
    out[5] = _residual(geo, pv, out[0], out[1], out[2], out[3], out[4], 1.0, tx0, tx1, tx2,
                       tau1, tau2, M, 5)
    disturbance_at(t, ext, dist, 3, dacc)
    for i in range(3):
        out[i] += dacc[i]


@njit(cache=True, error_model="numpy")
def _rates_into(y, acc, dy):
    """``dy[2:13]`` of the state derivative, whatever the contact does:
    qdot = 0.5 [0, omega] (x) q (world-frame omega), omega' and q'' from ``acc``."""
    om0, om1, om2 = y[6], y[7], y[8]
    qw, qx, qy, qz = y[2], y[3], y[4], y[5]
    dy[2] = 0.5 * (-om0 * qx - om1 * qy - om2 * qz)
    dy[3] = 0.5 * (om0 * qw + om1 * qz - om2 * qy)
    dy[4] = 0.5 * (-om0 * qz + om1 * qw + om2 * qx)
    dy[5] = 0.5 * (om0 * qy - om1 * qx + om2 * qw)
    dy[6] = acc[0]
    dy[7] = acc[1]
    dy[8] = acc[2]
    dy[9] = y[11]
    dy[10] = y[12]
    dy[11] = acc[3]
    dy[12] = acc[4]


@njit(cache=True, error_model="numpy")
def _deriv_into(y, t, tau1, tau2, pv, ext, dist, M, geo, dacc, acc, dy):
    _accel_into(y, t, tau1, tau2, pv, ext, dist, M, geo, dacc, acc)
    R = pv[2]
    om0, om1 = y[6], y[7]
    dy[0] = R * om1
    dy[1] = -R * om0
    _rates_into(y, acc, dy)


@njit(cache=True, error_model="numpy")
def ball_plant_accel(y, t, tau, pv, ext, dist):
    """``[omega'(3), q''(2), lambda]`` (6,) at state y (13,) and time t [s].

    tau (2,) [N m]; lambda [N m] = joint torque along ``s1 x s2`` (constraint torque
    on the pendulum, the shell receives ``-lambda``), evaluated without ``d_acc``.
    """
    M = np.empty((5, 6))
    geo = np.empty(13)
    dacc = np.empty(3)
    out = np.empty(6)
    _accel_into(y, t, tau[0], tau[1], pv, ext, dist, M, geo, dacc, out)
    return out


@njit(cache=True, error_model="numpy")
def ball_plant_deriv(y, t, tau, pv, ext, dist):
    """State derivative (13,) of the ball plant at (y, t) with torques tau (2,)."""
    M = np.empty((5, 6))
    geo = np.empty(13)
    dacc = np.empty(3)
    acc = np.empty(6)
    dy = np.empty(13)
    _deriv_into(y, t, tau[0], tau[1], pv, ext, dist, M, geo, dacc, acc, dy)
    return dy


@njit(cache=True, error_model="numpy")
def ball_plant_rk4(y, t, tau, dt, n_steps, pv, ext, dist):
    """Advance the ball plant ``n_steps`` classical RK4 steps of ``dt`` with constant tau.

    Zero-order hold on tau (2,); the disturbance follows time. The quaternion is
    renormalised after each step. Returns the new state (13,); y is not modified.
    """
    x = y.copy()
    rk4_into(x, t, tau[0], tau[1], dt, n_steps, pv, ext, dist, np.empty((5, 6)),
             np.empty((8, 13)))
    return x


@njit(cache=True, error_model="numpy")
def rk4_into(x, t, tau1, tau2, dt, n_steps, pv, ext, dist, M, W):
    """:func:`ball_plant_rk4` on ``x`` (13,) in place, with its scratch passed in: ``M``
    (5, 6) and ``W`` (8, 13) (rows: geometry, d_acc, accelerations, the stage point,
    k1..k4), so that a caller stepping many times allocates them once."""
    geo = W[0]
    dacc = W[1, 0:3]
    acc = W[2, 0:6]
    tmp = W[3]
    k1 = W[4]
    k2 = W[5]
    k3 = W[6]
    k4 = W[7]
    n = 13
    for step in range(n_steps):
        ts = t + step * dt
        _deriv_into(x, ts, tau1, tau2, pv, ext, dist, M, geo, dacc, acc, k1)
        for i in range(n):
            tmp[i] = x[i] + 0.5 * dt * k1[i]
        _deriv_into(tmp, ts + 0.5 * dt, tau1, tau2, pv, ext, dist, M, geo, dacc, acc, k2)
        for i in range(n):
            tmp[i] = x[i] + 0.5 * dt * k2[i]
        _deriv_into(tmp, ts + 0.5 * dt, tau1, tau2, pv, ext, dist, M, geo, dacc, acc, k3)
        for i in range(n):
            tmp[i] = x[i] + dt * k3[i]
        _deriv_into(tmp, ts + dt, tau1, tau2, pv, ext, dist, M, geo, dacc, acc, k4)
        for i in range(n):
            x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        qn = math.sqrt(x[2] ** 2 + x[3] ** 2 + x[4] ** 2 + x[5] ** 2)
        for i in range(2, 6):
            x[i] /= qn


@njit(cache=True, error_model="numpy")
def energy_with_slip(y, pv, s0, s1):
    """Total energy [J] of the plant state (13,) whose centre moves with
    ``v_c = omega x r + (s0, s1, 0)`` (``s`` the contact's slip velocity, zero when rolling);
    potential measured from the floor."""
    m, mp, R, l, g, Js, Jpc = pv[0], pv[1], pv[2], pv[3], pv[4], pv[5], pv[6]
    om0, om1, om2 = y[6], y[7], y[8]
    q1, q2, dq1, dq2 = y[9], y[10], y[11], y[12]
    c1, sn1 = math.cos(q1), math.sin(q1)
    a1, a2 = l * math.sin(q2), -l * math.cos(q2)
    rh0, rh1, rh2 = sn1 * a2, a1, c1 * a2
    w0, w1, w2 = c1 * dq2, dq1, -sn1 * dq2
    vc0, vc1, vc2 = _cross(om0, om1, om2, 0.0, 0.0, R)
    vc0 += s0
    vc1 += s1
    u0, u1, u2 = _cross(w0, w1, w2, rh0, rh1, rh2)
    vp0, vp1, vp2 = vc0 + u0, vc1 + u1, vc2 + u2
    kin = 0.5 * m * (vc0 * vc0 + vc1 * vc1 + vc2 * vc2)
    kin += 0.5 * Js * (om0 * om0 + om1 * om1 + om2 * om2)
    kin += 0.5 * mp * (vp0 * vp0 + vp1 * vp1 + vp2 * vp2)
    kin += 0.5 * Jpc * (w0 * w0 + w1 * w1 + w2 * w2)
    return kin + m * g * R + mp * g * (R + rh2)


@njit(cache=True, error_model="numpy")
def ball_plant_energy(y, pv):
    """Total energy [J] of the plant state (13,), rolling; potential measured from the floor."""
    return energy_with_slip(y, pv, 0.0, 0.0)


@njit(cache=True, error_model="numpy")
def ball_plant_power(y, t, tau, pv, ext, dist):
    """Power [W] of all non-conservative torques at (y, t): ``dE/dt`` without ``d_acc``.

    Motor ``tau . q'`` + external/resistance torque ``. omega`` - joint torque ``T . omega``
    (the shell receives ``-T``; ``T`` includes the constraint torque ``lambda``).
    """
    M = np.empty((5, 6))
    geo = np.empty(13)
    dacc = np.empty(3)
    acc = np.empty(6)
    _accel_into(y, t, tau[0], tau[1], pv, ext, dist, M, geo, dacc, acc)
    # joint torque T on the pendulum in the basis (s1, s2, n3), which is orthonormal
    s20, s22 = geo[3], geo[4]
    n0, n2 = geo[11], geo[12]
    tau1, tau2, lam = tau[0], tau[1], acc[5]
    t0 = s20 * tau2 + n0 * lam
    t1 = tau1
    t2 = s22 * tau2 + n2 * lam
    om0, om1, om2 = y[6], y[7], y[8]
    b, cc, eps = ext[6], ext[7], ext[8]
    wn = math.sqrt(om0 * om0 + om1 * om1 + om2 * om2 + eps * eps)
    k = b + cc / wn
    tx0 = ext[3] - k * om0
    tx1 = ext[4] - k * om1
    tx2 = ext[5] - k * om2
    p = tau1 * y[11] + tau2 * y[12]
    p += (tx0 - t0) * om0 + (tx1 - t1) * om1 + (tx2 - t2) * om2
    return p
