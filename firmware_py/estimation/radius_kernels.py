"""The compiled per-sample kernel of the rolling-radius estimator and its band-pass design.

:class:`firmware_py.estimation.radius.RollingRadiusEstimator` holds the state and
parameter vectors laid out here and calls :func:`_radius_kernel` once per IMU sample; the
method (measurement, band-pass ``G``, excitation gate, Kalman update) is in that module's
docstring. The filter design (:func:`_butter2`, :func:`_impulse_energy`) runs once, at
construction, in Python.
"""

from __future__ import annotations

import math

from numba import njit

from firmware_py.model.rotations import quat_to_matrix

__all__ = ["ST_REJECTED", "ST_WARMUP", "ST_UPDATED", "ST_GATED", "ST_LOW_EXCITATION"]

#: status codes of :meth:`RollingRadiusEstimator.update`
ST_REJECTED = 0   # non-finite input, nothing changed
ST_WARMUP = 1     # filters running, no radius update yet
ST_UPDATED = 2    # radius updated from both axes
ST_GATED = 3      # at least one axis skipped by the gate
ST_LOW_EXCITATION = 4  # band-passed regressor too weak against its own noise: no update

# state layout (float64 vector)
_NX = 7          # radius, accelerometer bias residual (3), attitude error (3)
_THETA = 0       # 7: the parameters (module docstring)
_P = 7           # 49: their covariance, row-major
_V, _N, _XPOW = 56, 57, 58
_PREV_W = 59     # 3: previous body omega
_PREV_F = 62     # 3: previous world specific force
_Q0 = 65         # 4: own attitude (w, x, y, z) body -> world
_BIAS = 69       # 6: smoothed gyro and accelerometer biases of the shell estimator
_FILT = 75       # 16 channels (z 2, x 2, bias 6, attitude 6) x up to 4 biquads x 2 states
_N_STATE = _FILT + 128

# parameter layout
(_DT, _RMIN, _RMAX, _Q, _KAPPA, _BETA, _GATE2, _NWARM, _KPULL, _XMIN, _NHP, _NLP, _NB, _QB,
 _KBIAS, _NE, _QE, _B0H, _B1H, _B2H, _A1H,
 _A2H, _B0L, _B1L, _B2L, _A1L, _A2L) = range(27)


def _butter2(fc_hz: float, fs_hz: float, highpass: bool) -> tuple[float, ...]:
    """Second-order Butterworth biquad ``(b0, b1, b2, a1, a2)``, bilinear with prewarping."""
    k = math.tan(math.pi * fc_hz / fs_hz)
    q = 1.0 / math.sqrt(2.0)
    norm = 1.0 / (1.0 + k / q + k * k)
    a1 = 2.0 * (k * k - 1.0) * norm
    a2 = (1.0 - k / q + k * k) * norm
    if highpass:
        return norm, -2.0 * norm, norm, a1, a2
    b0 = k * k * norm
    return b0, 2.0 * b0, b0, a1, a2


def _impulse_energy(stages: list[tuple[float, ...]], n: int, diff_dt: float = 0.0) -> float:
    """``sum(h_k^2)`` over ``n`` samples of the biquad cascade ``stages`` (direct form II
    transposed), preceded by ``(u_k - u_{k-1}) / diff_dt`` if ``diff_dt > 0``."""
    s = [[0.0, 0.0] for _ in stages]
    total = 0.0
    for i in range(n):
        y = 1.0 if i == 0 else 0.0
        if diff_dt > 0.0:
            y = (y - (1.0 if i == 1 else 0.0)) / diff_dt
        for (b0, b1, b2, a1, a2), sj in zip(stages, s, strict=True):
            w = b0 * y + sj[0]
            sj[0] = b1 * y - a1 * w + sj[1]
            sj[1] = b2 * y - a2 * w
            y = w
        total += y * y
    return total


@njit(cache=True)
def _biquad(u, st, i, b0, b1, b2, a1, a2):
    y = b0 * u + st[i]
    st[i] = b1 * u - a1 * y + st[i + 1]
    st[i + 1] = b2 * u - a2 * y
    return y


@njit(cache=True)
def _band(u, st, ch, par):
    """Channel ``ch`` of ``G``: ``_NHP`` high-pass then ``_NLP`` low-pass biquads."""
    i = _FILT + 8 * ch
    y = u
    for _ in range(int(par[_NHP])):
        y = _biquad(y, st, i, par[_B0H], par[_B1H], par[_B2H], par[_A1H], par[_A2H])
        i += 2
    for _ in range(int(par[_NLP])):
        y = _biquad(y, st, i, par[_B0L], par[_B1L], par[_B2L], par[_A1L], par[_A2L])
        i += 2
    return y


@njit(cache=True)
def _rotate(st, i0, v0, v1, v2, left):
    """``q <- Exp(v) q`` (left, world increment) or ``q Exp(v)``; ``q = st[i0:i0+4]``."""
    ang = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    if ang < 1e-12:
        return
    s = math.sin(0.5 * ang) / ang
    ew, ex, ey, ez = math.cos(0.5 * ang), v0 * s, v1 * s, v2 * s
    qw, qx, qy, qz = st[i0], st[i0 + 1], st[i0 + 2], st[i0 + 3]
    if left:
        aw, ax, ay, az, bw, bx, by, bz = ew, ex, ey, ez, qw, qx, qy, qz
    else:
        aw, ax, ay, az, bw, bx, by, bz = qw, qx, qy, qz, ew, ex, ey, ez
    rw = aw * bw - ax * bx - ay * by - az * bz
    rx = aw * bx + ax * bw + ay * bz - az * by
    ry = aw * by - ax * bz + ay * bw + az * bx
    rz = aw * bz + ax * by - ay * bx + az * bw
    n = 1.0 / math.sqrt(rw * rw + rx * rx + ry * ry + rz * rz)
    st[i0], st[i0 + 1], st[i0 + 2], st[i0 + 3] = rw * n, rx * n, ry * n, rz * n


@njit(cache=True)
def _radius_kernel(st, par, quat, M, lever, gyro, accel, bg, ba, Rm, Rn, work):
    """One IMU sample (module docstring). Returns an ``ST_*`` code; state ``st`` in place.

    ``Rm``, ``Rn`` (3, 3) and ``work`` (3 _NX,) work arrays.
    """
    for i in range(3):
        if not (math.isfinite(gyro[i]) and math.isfinite(accel[i]) and math.isfinite(bg[i])
                and math.isfinite(ba[i])):
            return ST_REJECTED
    qn = quat[0] * quat[0] + quat[1] * quat[1] + quat[2] * quat[2] + quat[3] * quat[3]
    if not (math.isfinite(qn) and qn > 1e-12):
        return ST_REJECTED
    n = 1.0 / math.sqrt(qn)
    ew, ex, ey, ez = quat[0] * n, quat[1] * n, quat[2] * n, quat[3] * n
    # the estimator's biases, smoothed: their fast part follows its accelerometer
    # innovations, which carry the radius mismatch at the regressor's frequencies
    count = st[_N]
    kb = 1.0 if count == 0.0 else par[_KBIAS]
    for i in range(3):
        st[_BIAS + i] += kb * (bg[i] - st[_BIAS + i])
        st[_BIAS + 3 + i] += kb * (ba[i] - st[_BIAS + 3 + i])
    # body-frame rate and specific force (mount applied, biases removed)
    g0, g1, g2 = gyro[0] - st[_BIAS], gyro[1] - st[_BIAS + 1], gyro[2] - st[_BIAS + 2]
    a0 = accel[0] - st[_BIAS + 3]
    a1 = accel[1] - st[_BIAS + 4]
    a2 = accel[2] - st[_BIAS + 5]
    w0 = M[0, 0] * g0 + M[0, 1] * g1 + M[0, 2] * g2
    w1 = M[1, 0] * g0 + M[1, 1] * g1 + M[1, 2] * g2
    w2 = M[2, 0] * g0 + M[2, 1] * g1 + M[2, 2] * g2
    f0 = M[0, 0] * a0 + M[0, 1] * a1 + M[0, 2] * a2
    f1 = M[1, 0] * a0 + M[1, 1] * a1 + M[1, 2] * a2
    f2 = M[2, 0] * a0 + M[2, 1] * a1 + M[2, 2] * a2
    st[_N] = count + 1.0
    if count == 0.0:
        # first sample: attitude from the estimator, filters at rest (zero in, zero out)
        st[_Q0], st[_Q0 + 1], st[_Q0 + 2], st[_Q0 + 3] = ew, ex, ey, ez
        Rn[:, :] = quat_to_matrix(st[_Q0:_Q0 + 4])
        for i in range(3):
            st[_PREV_F + i] = Rn[i, 0] * f0 + Rn[i, 1] * f1 + Rn[i, 2] * f2
        st[_PREV_W], st[_PREV_W + 1], st[_PREV_W + 2] = w0, w1, w2
        return ST_WARMUP
    dt = par[_DT]
    Rm[:, :] = quat_to_matrix(st[_Q0:_Q0 + 4])              # attitude at t_{k-1}
    m0 = 0.5 * (w0 + st[_PREV_W])
    m1 = 0.5 * (w1 + st[_PREV_W + 1])
    m2 = 0.5 * (w2 + st[_PREV_W + 2])
    d0 = (w0 - st[_PREV_W]) / dt
    d1 = (w1 - st[_PREV_W + 1]) / dt
    d2 = (w2 - st[_PREV_W + 2]) / dt
    st[_PREV_W], st[_PREV_W + 1], st[_PREV_W + 2] = w0, w1, w2
    # own attitude: the gyro's increment, then a slow pull towards the estimator's
    _rotate(st, _Q0, m0 * dt, m1 * dt, m2 * dt, False)
    cw, cx, cy, cz = st[_Q0], -st[_Q0 + 1], -st[_Q0 + 2], -st[_Q0 + 3]
    rw = ew * cw - ex * cx - ey * cy - ez * cz              # e = q_est conj(q_own)
    rx = ew * cx + ex * cw + ey * cz - ez * cy
    ry = ew * cy - ex * cz + ey * cw + ez * cx
    rz = ew * cz + ex * cy - ey * cx + ez * cw
    sg = 2.0 * par[_KPULL] * dt * (1.0 if rw >= 0.0 else -1.0)
    _rotate(st, _Q0, sg * rx, sg * ry, sg * rz, True)
    Rn[:, :] = quat_to_matrix(st[_Q0:_Q0 + 4])              # attitude at t_k
    # world specific force at t_k; midpoint rotation = mean of the two matrices
    # (orthogonal to O(|omega dt|^2)) for the difference quotient, rate and lever arm
    fm0 = fm1 = fm2 = am0 = am1 = am2 = wm0 = wm1 = wm2 = pm0 = pm1 = pm2 = 0.0
    for i in range(3):
        fwi = Rn[i, 0] * f0 + Rn[i, 1] * f1 + Rn[i, 2] * f2
        fmi = 0.5 * (fwi + st[_PREV_F + i])
        st[_PREV_F + i] = fwi
        r0 = 0.5 * (Rm[i, 0] + Rn[i, 0])
        r1 = 0.5 * (Rm[i, 1] + Rn[i, 1])
        r2 = 0.5 * (Rm[i, 2] + Rn[i, 2])
        ai = r0 * d0 + r1 * d1 + r2 * d2
        wi = r0 * m0 + r1 * m1 + r2 * m2
        pi = r0 * lever[0] + r1 * lever[1] + r2 * lever[2]
        if i == 0:
            fm0, am0, wm0, pm0 = fmi, ai, wi, pi
        elif i == 1:
            fm1, am1, wm1, pm1 = fmi, ai, wi, pi
        else:
            fm2, am2, wm2, pm2 = fmi, ai, wi, pi
    # lever-arm terms alpha x p + omega x (omega x p), horizontal components
    c0 = wm1 * pm2 - wm2 * pm1
    c1 = wm2 * pm0 - wm0 * pm2
    c2 = wm0 * pm1 - wm1 * pm0
    l0 = (am1 * pm2 - am2 * pm1) + (wm1 * c2 - wm2 * c1)
    l1 = (am2 * pm0 - am0 * pm2) + (wm2 * c0 - wm0 * c2)
    z0 = _band(fm0 - l0, st, 0, par)
    z1 = _band(fm1 - l1, st, 1, par)
    x0 = _band(am1, st, 2, par)
    x1 = _band(-am0, st, 3, par)
    nb = int(par[_NB])
    ne = int(par[_NE])
    n = 1 + nb + ne
    H = work[0:2 * _NX]  # regressor rows: axis i -> H[_NX i : _NX (i + 1)]
    Ph = work[2 * _NX:3 * _NX]
    H[0] = x0
    H[_NX] = x1
    for j in range(3):
        # world force of a sensor-frame bias: C; of a body-frame attitude error
        # (R_true = R Exp(e)): R (f_b x e) = hat(f_w) R e.  Midpoint values, rows x, y.
        c0 = 0.0
        c1 = 0.0
        for m in range(3):
            c0 += 0.5 * (Rm[0, m] + Rn[0, m]) * M[m, j]
            c1 += 0.5 * (Rm[1, m] + Rn[1, m]) * M[m, j]
        r0j = 0.5 * (Rm[0, j] + Rn[0, j])
        r1j = 0.5 * (Rm[1, j] + Rn[1, j])
        r2j = 0.5 * (Rm[2, j] + Rn[2, j])
        if nb:
            H[1 + j] = _band(c0, st, 4 + j, par)
            H[_NX + 1 + j] = _band(c1, st, 7 + j, par)
        if ne:
            H[1 + nb + j] = _band(-fm2 * r1j + fm1 * r2j, st, 10 + j, par)
            H[_NX + 1 + nb + j] = _band(fm2 * r0j - fm0 * r2j, st, 13 + j, par)
    P = st[_P:_P + _NX * _NX]
    P[0] += par[_Q] * dt
    for j in range(1, 1 + nb):
        P[(_NX + 1) * j] += par[_QB] * dt
    for j in range(1 + nb, n):
        P[(_NX + 1) * j] += par[_QE] * dt
    v = st[_V]
    beta = par[_BETA]
    xpow = st[_XPOW] + beta * (x0 * x0 + x1 * x1 - st[_XPOW])
    st[_XPOW] = xpow
    warm = count < par[_NWARM]
    weak = xpow < par[_XMIN]
    status = ST_WARMUP if warm else (ST_LOW_EXCITATION if weak else ST_UPDATED)
    for i in range(2):
        h = H[_NX * i:_NX * (i + 1)]
        r = z0 if i == 0 else z1
        sp = 0.0
        for a in range(n):
            r -= h[a] * st[_THETA + a]
            acc = 0.0
            for b in range(n):
                acc += P[_NX * a + b] * h[b]
            Ph[a] = acc
            sp += h[a] * acc
        if not warm and r * r > par[_GATE2] * (sp + v):
            status = ST_GATED
            continue
        v += beta * (r * r - v)
        if warm or weak:
            continue
        S = sp + v * par[_KAPPA]
        for a in range(n):
            st[_THETA + a] += Ph[a] / S * r
        for a in range(n):
            for b in range(n):
                P[_NX * a + b] -= Ph[a] * Ph[b] / S
    theta = st[_THETA]
    if theta < par[_RMIN]:
        st[_THETA] = par[_RMIN]
    elif theta > par[_RMAX]:
        st[_THETA] = par[_RMAX]
    st[_V] = v
    return status
