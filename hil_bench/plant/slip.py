"""Friction-limited rolling of the ball plant: stick, slip and creep at the contact.

The rolling plant (``hil_bench.plant.ball_kernels``) imposes ``a_c = alpha x r`` and takes
whatever contact force ``F`` the motion needs. Here the contact has Coulomb friction
``mu``: the extended state ``[y (13), s (2)]`` carries the horizontal slip velocity of the
contact point, ``s = v_c - omega x r`` (``v_c`` the shell centre's velocity).

* **Stick** (``s = 0``): the rolling solution of ``ball_kernels._accel_into``; its contact force
  ``F = m a_c + P``, ``P = mp (a_c + rho'' - g_vec)``, normal load ``N = F_z``. If
  ``|F_h| <= mu N`` the shell rolls (``s' = 0``), else it starts to slip with the friction
  force along the force it needed.
* **Slip** (``s != 0``): the friction force is ``F_h = -mu N s / |s|`` (kinetic = static
  coefficient) and the centre's horizontal acceleration ``a_c`` joins the unknowns; the
  seven equations (shell moment 3, joints 2, shell horizontal force
  ``m a_c = F_h - P_h`` 2) are affine in ``(alpha, q'', a_c)`` for the fixed direction
  and are solved like the rolling five; ``s' = a_c - (alpha x r)_h``. The friction force
  does the work ``F_h . s = -mu N |s| <= 0``: slip dissipates.
* A slip that the friction would stop within the coming step (``-s^ . s' dt >= |s|``) is
  stopped at its start, and a step that reverses ``s`` (or leaves it under
  ``SLIP_EPS``) ends it: ``s = 0`` and the stick test decides again. RK4's stages across
  the discontinuity of ``-s/|s|`` would otherwise average the friction away and hold a
  spurious slip of a few mm/s.
* **Creep** (optional, ``creep`` [1/N]): below the friction limit a rolling contact
  slides slowly in proportion to the tangential force (creepage ``xi = -F_h creep``,
  Carter's linear law), so the centre moves at ``omega x r + xi |omega x r|``. It is
  kinematic (position only: the energy it dissipates is not accounted).

With ``mu`` so large that the cone never binds and ``creep = 0`` the first 13 states
evolve by exactly the rolling plant's arithmetic (tested to 1e-12).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hil_bench.plant.ball_kernels import _accel_into, _cross, _rates_into, energy_with_slip
from hil_bench.plant.effects import disturbance_at

__all__ = ["SLIP_EPS", "slip_rk4", "slip_deriv", "contact_force", "slip_energy"]

#: Slip speed [m/s] under which a slip that decays ends.
SLIP_EPS = 1e-6


@njit(cache=True, error_model="numpy")
def _rho_ddot(geo, be0, be1):
    """``rho''`` at pendulum accelerations ``q''`` (``geo`` as ``ball_kernels._accel_into``
    fills it)."""
    rh0, rh1, rh2 = geo[0], geo[1], geo[2]
    wd0 = geo[3] * be1 + geo[8]
    wd1 = be0
    wd2 = geo[4] * be1 + geo[10]
    r0, r1, r2 = _cross(wd0, wd1, wd2, rh0, rh1, rh2)
    u0, u1, u2 = _cross(geo[5], geo[6], geo[7], rh0, rh1, rh2)
    v0, v1, v2 = _cross(geo[5], geo[6], geo[7], u0, u1, u2)
    return r0 + v0, r1 + v1, r2 + v2, wd0, wd1, wd2


@njit(cache=True, error_model="numpy")
def contact_force(geo, pv, be0, be1, ac0, ac1):
    """Contact force ``(F_x, F_y, N)`` on the shell for pendulum accelerations ``q''`` and
    centre acceleration ``a_c`` (horizontal)."""
    m, mp, g = pv[0], pv[1], pv[4]
    r0, r1, r2, _, _, _ = _rho_ddot(geo, be0, be1)
    p0 = mp * (ac0 + r0)
    p1 = mp * (ac1 + r1)
    p2 = mp * (r2 + g)
    return m * ac0 + p0, m * ac1 + p1, m * g + p2


@njit(cache=True, error_model="numpy")
def _slip_residual(geo, pv, un, bias, tx0, tx1, tx2, tau1, tau2, mu, d0, d1, out, col):
    """Residual (7) of the slipping contact at unknowns ``un = (alpha, q'', a_c)``."""
    m, mp, R, g, Js, Jpc = pv[0], pv[1], pv[2], pv[4], pv[5], pv[6]
    rh0, rh1, rh2 = geo[0], geo[1], geo[2]
    s20, s22 = geo[3], geo[4]
    al0, al1, al2, be0, be1, ac0, ac1 = un[0], un[1], un[2], un[3], un[4], un[5], un[6]
    wd0 = s20 * be1 + bias * geo[8]
    wd1 = be0
    wd2 = s22 * be1 + bias * geo[10]
    r0, r1, r2 = _cross(wd0, wd1, wd2, rh0, rh1, rh2)
    if bias != 0.0:
        u0, u1, u2 = _cross(geo[5], geo[6], geo[7], rh0, rh1, rh2)
        v0, v1, v2 = _cross(geo[5], geo[6], geo[7], u0, u1, u2)
        r0 += v0
        r1 += v1
        r2 += v2
    p0 = mp * (ac0 + r0)
    p1 = mp * (ac1 + r1)
    p2 = mp * (r2 + bias * g)
    nz = m * g * bias + p2
    f0 = mu * nz * d0
    f1 = mu * nz * d1
    x0, x1, x2 = _cross(rh0, rh1, rh2, p0, p1, p2)
    t0 = Jpc * wd0 + x0
    t1 = Jpc * wd1 + x1
    t2 = Jpc * wd2 + x2
    out[0, col] = Js * al0 - R * f1 + t0 - bias * tx0
    out[1, col] = Js * al1 + R * f0 + t1 - bias * tx1
    out[2, col] = Js * al2 + t2 - bias * tx2
    out[3, col] = t1 - bias * tau1
    out[4, col] = s20 * t0 + s22 * t2 - bias * tau2
    out[5, col] = m * ac0 + p0 - f0
    out[6, col] = m * ac1 + p1 - f1


@njit(cache=True, error_model="numpy")
def _solve(M, n, out):
    """Solve ``M[:, :n] x = M[:, n]`` in place (partial pivoting) into ``out[:n]``."""
    for c in range(n):
        piv = c
        best = abs(M[c, c])
        for r in range(c + 1, n):
            if abs(M[r, c]) > best:
                best = abs(M[r, c])
                piv = r
        if piv != c:
            for j in range(c, n + 1):
                tmp = M[c, j]
                M[c, j] = M[piv, j]
                M[piv, j] = tmp
        for r in range(c + 1, n):
            f = M[r, c] / M[c, c]
            for j in range(c + 1, n + 1):
                M[r, j] -= f * M[c, j]
    for i in range(n - 1, -1, -1):
        acc = M[i, n]
        for j in range(i + 1, n):
            acc -= M[i, j] * out[j]
        out[i] = acc / M[i, i]


@njit(cache=True, error_model="numpy")
def _slip_accel(y, t, tau1, tau2, pv, ext, dist, geo, mu, d0, d1, out7):
    """Accelerations ``(alpha + d_acc, q'', a_c)`` (7,) while slipping along ``-d``."""
    om0, om1, om2 = y[6], y[7], y[8]
    b, cc, eps = ext[6], ext[7], ext[8]
    wn = math.sqrt(om0 * om0 + om1 * om1 + om2 * om2 + eps * eps)
    k = b + cc / wn
    tx0 = ext[3] - k * om0
    tx1 = ext[4] - k * om1
    tx2 = ext[5] - k * om2
    M7 = np.empty((7, 8))
    un = np.zeros(7)
    _slip_residual(geo, pv, un, 1.0, tx0, tx1, tx2, tau1, tau2, mu, d0, d1, M7, 7)
    for c in range(7):
        un[:] = 0.0
        un[c] = 1.0
        _slip_residual(geo, pv, un, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, mu, d0, d1, M7, c)
    for i in range(7):
        M7[i, 7] = -M7[i, 7]
    _solve(M7, 7, out7)
    dacc = np.empty(3)
    disturbance_at(t, ext, dist, 3, dacc)
    for i in range(3):
        out7[i] += dacc[i]


@njit(cache=True, error_model="numpy")
def slip_deriv(y, t, tau1, tau2, pv, ext, dist, mu, creep, dy, ac_out):
    """Derivative ``dy`` (15,) of ``[y, s]``; ``ac_out`` (3,) <- the centre's acceleration
    (world; ``omega' x r`` while rolling, the fictitious ``d_acc`` included, as the
    rolling plant's centre moves).

    Returns 1 while slipping, 0 while rolling.
    """
    M = np.empty((5, 6))
    geo = np.empty(13)
    dacc = np.empty(3)
    acc = np.empty(6)
    R = pv[2]
    om0, om1 = y[6], y[7]
    s0, s1 = y[13], y[14]
    sn = math.sqrt(s0 * s0 + s1 * s1)
    slipping = 0
    d0 = 0.0
    d1 = 0.0
    _accel_into(y, t, tau1, tau2, pv, ext, dist, M, geo, dacc, acc)
    if sn > 0.0:
        slipping = 1
        d0, d1 = -s0 / sn, -s1 / sn
    else:
        # the rolling solution's contact force, with alpha before d_acc was added
        ac0 = (acc[1] - dacc[1]) * R
        ac1 = -(acc[0] - dacc[0]) * R
        f0, f1, nz = contact_force(geo, pv, acc[3], acc[4], ac0, ac1)
        fh = math.sqrt(f0 * f0 + f1 * f1)
        if fh > mu * max(nz, 0.0):
            slipping = 1
            d0, d1 = f0 / fh, f1 / fh
    vx = R * om1
    vy = -R * om0
    if slipping:
        a7 = np.empty(7)
        _slip_accel(y, t, tau1, tau2, pv, ext, dist, geo, mu, d0, d1, a7)
        for i in range(5):
            acc[i] = a7[i]
        # s' = a_c - (alpha x r)_h, alpha without d_acc (a fictitious acceleration; dacc
        # holds it from the rolling solution)
        dy[13] = a7[5] - R * (a7[1] - dacc[1])
        dy[14] = a7[6] + R * (a7[0] - dacc[0])
        # the centre's acceleration: d/dt (omega x r + s), d_acc included as in rolling
        ac_out[0] = a7[5] + R * dacc[1]
        ac_out[1] = a7[6] - R * dacc[0]
        ac_out[2] = 0.0
        dy[0] = vx + s0
        dy[1] = vy + s1
    else:
        dy[13] = 0.0
        dy[14] = 0.0
        ac_out[0] = acc[1] * R
        ac_out[1] = -acc[0] * R
        ac_out[2] = 0.0
        if creep > 0.0:
            f0, f1, _ = contact_force(geo, pv, acc[3], acc[4], (acc[1] - dacc[1]) * R,
                                      -(acc[0] - dacc[0]) * R)
            v = math.sqrt(vx * vx + vy * vy)
            vx -= creep * f0 * v
            vy -= creep * f1 * v
        dy[0] = vx
        dy[1] = vy
    _rates_into(y, acc, dy)
    return slipping


@njit(cache=True, error_model="numpy")
def slip_rk4(y, t, tau, dt, n_steps, pv, ext, dist, mu, creep):
    """``n_steps`` RK4 steps of ``[y (13), s (2)]`` with constant ``tau``; the slip ends
    as the module docstring says. Returns the new state."""
    n = 15
    x = y.copy()
    tmp = np.empty(n)
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    ac = np.empty(3)
    tau1, tau2 = tau[0], tau[1]
    for step in range(n_steps):
        ts = t + step * dt
        sx, sy = x[13], x[14]
        slipping = slip_deriv(x, ts, tau1, tau2, pv, ext, dist, mu, creep, k1, ac)
        if slipping and (sx != 0.0 or sy != 0.0):
            # friction that would stop the slip within this step stops it now: RK4's
            # stages across the discontinuity of -s/|s| would otherwise average the
            # friction away and hold a spurious small slip
            sn = math.sqrt(sx * sx + sy * sy)
            decel = -(sx * k1[13] + sy * k1[14]) / sn
            if decel * dt >= sn:
                x[13] = 0.0
                x[14] = 0.0
                sx = 0.0
                sy = 0.0
                slipping = slip_deriv(x, ts, tau1, tau2, pv, ext, dist, mu, creep, k1, ac)
        for i in range(n):
            tmp[i] = x[i] + 0.5 * dt * k1[i]
        slip_deriv(tmp, ts + 0.5 * dt, tau1, tau2, pv, ext, dist, mu, creep, k2, ac)
        for i in range(n):
            tmp[i] = x[i] + 0.5 * dt * k2[i]
        slip_deriv(tmp, ts + 0.5 * dt, tau1, tau2, pv, ext, dist, mu, creep, k3, ac)
        for i in range(n):
            tmp[i] = x[i] + dt * k3[i]
        slip_deriv(tmp, ts + dt, tau1, tau2, pv, ext, dist, mu, creep, k4, ac)
        for i in range(n):
            x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        qn = math.sqrt(x[2] ** 2 + x[3] ** 2 + x[4] ** 2 + x[5] ** 2)
        for i in range(2, 6):
            x[i] /= qn
        if slipping and (sx * x[13] + sy * x[14] < 0.0
                         or x[13] * x[13] + x[14] * x[14] < SLIP_EPS * SLIP_EPS):
            x[13] = 0.0
            x[14] = 0.0
    return x


@njit(cache=True, error_model="numpy")
def slip_energy(y, pv):
    """Total energy [J] of ``[y, s]``: as ``ball_plant_energy`` with ``v_c = omega x r + s``."""
    return energy_with_slip(y, pv, y[13], y[14])
