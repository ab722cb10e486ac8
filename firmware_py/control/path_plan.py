"""Time parametrisation of planar paths within speed, acceleration and jerk limits: the
limits derived from the model, the waypoint planner and the spline of timed samples
(the construction of firmware_py.control.paths; see its docstring and docs/ball-robot.md
section 10). Only +, -, *, / and ``math.sqrt`` in a fixed order: the same bits everywhere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from firmware_py.config.reference import PathLimits
from firmware_py.config.typed import ConfigError, require
from firmware_py.control.path_kernels import pieces_eval

__all__ = ["PathLimits", "ResolvedLimits", "robot_limits", "resolve_limits",
           "plan_waypoints", "spline_pieces", "BLEND_DEV", "DEFAULT_SPEED_MAX"]

BLEND_DEV = 0.09375          # integral of (3 s^2 - 2 s^3) over s in [0, 1/2]
DEFAULT_SPEED_MAX = 1.0      # m/s: a lab default, not a limit of the pendulum (docs)


@dataclass(frozen=True)
class ResolvedLimits:
    """Limits a path is planned and checked with."""

    speed: float
    acc: float
    jerk: float


def _sym2_max_eig(a: float, b: float, d: float) -> float:
    """Largest eigenvalue of the symmetric ``[[a, b], [b, d]]`` (closed form)."""
    h = 0.5 * (a - d)
    return 0.5 * (a + d) + math.sqrt(h * h + b * b)


def robot_limits(model: Any, tilt_max: float, dq_max: float) -> tuple[float, float]:
    """``(a_tilt, j_tilt)``: centre acceleration [m/s^2] the pendulum produces at
    ``tilt_max``, and its rate [m/s^3] at the tilt-rate limit ``dq_max``, in the weakest
    direction, quasi-statically at rest (docs/ball-robot.md, "Paths").

    Shell rows of eq. (2) at ``q = q' = 0``: ``H_oo,xy alpha = m_p g l (sin q2, sin q1 cos q2)``;
    the centre accelerates at ``R |alpha|`` (``A_p`` is ``R`` times a rotation), so
    ``a = R m_p g l sin(tilt) / lambda_max(H_oo,xy)`` and ``da/dtilt <= R m_p g l / lambda_max``.
    """
    from firmware_py.model.ball import ball_param_vector, ball_terms_into

    W = np.empty((5, 6))
    ball_terms_into(0.0, 0.0, 0.0, 0.0, ball_param_vector(model), W)
    lam = _sym2_max_eig(float(W[0, 0]), 0.5 * (float(W[0, 1]) + float(W[1, 0])), float(W[1, 1]))
    k = model.R * model.mp * model.g * model.l / lam
    return k * math.sin(tilt_max), k * dq_max


def resolve_limits(lim: PathLimits, model: Any, gains: Any) -> ResolvedLimits:
    """The limits of ``[reference.limits]``, the missing ones from :func:`robot_limits`."""
    a_tilt, j_tilt = robot_limits(model, gains.tilt_max, gains.dq_max)
    return ResolvedLimits(
        speed=lim.speed_max if lim.speed_max is not None else DEFAULT_SPEED_MAX,
        acc=lim.acc_max if lim.acc_max is not None else lim.acc_share * a_tilt,
        jerk=lim.jerk_max if lim.jerk_max is not None else lim.acc_share * j_tilt)


# ---------------------------------------------------------------------------- pieces
def _transition_time(dv: float, lim: ResolvedLimits) -> float:
    """Shortest ``T`` of a velocity transition of size ``|dv|`` within ``lim``."""
    if dv <= 0.0:
        return 0.0
    return max(1.5 * dv / lim.acc, math.sqrt(6.0 * dv / lim.jerk))


def _transition_row(t0: float, T: float, p0: tuple[float, float], va: tuple[float, float],
                    dv: tuple[float, float]) -> list[float]:
    """Power-basis row of the smooth velocity transition (module docstring)."""
    row = [t0, T]
    for ax in range(2):
        row += [p0[ax], va[ax], 0.0, dv[ax] / (T * T), -0.5 * dv[ax] / (T * T * T)]
    return row


def _const_velocity_row(t0: float, T: float, p0: tuple[float, float],
                        v: tuple[float, float]) -> list[float]:
    return [t0, T, p0[0], v[0], 0.0, 0.0, 0.0, p0[1], v[1], 0.0, 0.0, 0.0]


def _bisect_max(ok, lo: float, hi: float, n: int = 60) -> float:
    """Largest ``x`` in ``[lo, hi]`` with ``ok(x)`` (``ok`` monotone, ``ok(lo)`` true)."""
    if ok(hi):
        return hi
    for _ in range(n):
        mid = 0.5 * (lo + hi)
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return lo


def plan_waypoints(points: list[tuple[float, float]], speed: float, tolerance: float,
                   lim: ResolvedLimits, where: str = "reference") -> np.ndarray:
    """Piece table through ``points`` (the first is the start), from rest to rest.

    Corner speeds ``c_i`` are the largest whose blend passes within ``tolerance`` of the
    waypoint and fits the segments; each segment then accelerates to the largest cruise speed
    ``<= speed`` that fits, and slows for the next corner. Raises :class:`ConfigError` naming
    the point for a zero-length segment or a speed above the limit.
    """
    require(speed > 0, f"{where}.speed", f"must be > 0, got {speed!r}")
    require(speed <= lim.speed, f"{where}.speed",
            f"{speed!r} m/s is above the speed limit {lim.speed:g} m/s")
    require(tolerance >= 0, f"{where}.corner_tolerance", f"must be >= 0, got {tolerance!r}")
    require(len(points) >= 2, f"{where}.points", "a path needs at least one point to go to")
    pts = [(float(x), float(y)) for x, y in points]
    n = len(pts)
    L, U = [], []
    for i in range(n - 1):
        dx, dy = pts[i + 1][0] - pts[i][0], pts[i + 1][1] - pts[i][1]
        d = math.sqrt(dx * dx + dy * dy)
        require(d > 1e-6, f"{where}.points",
                f"point {i + 1} {pts[i + 1]} repeats point {i} (a segment of length {d:.3g} m)")
        L.append(d)
        U.append((dx / d, dy / d))
    # |u_out - u_in| at each point (0 at the ends, which are at rest)
    turn = [0.0] * n
    for i in range(1, n - 1):
        ex, ey = U[i][0] - U[i - 1][0], U[i][1] - U[i - 1][1]
        turn[i] = math.sqrt(ex * ex + ey * ey)

    def blend_T(i: int, c: float) -> float:
        return _transition_time(c * turn[i], lim)

    def blend_len(i: int, c: float) -> float:
        return 0.5 * c * blend_T(i, c)

    def trans_len(a: float, b: float) -> float:
        return 0.5 * (a + b) * _transition_time(abs(a - b), lim)

    c = [0.0] * n
    for i in range(1, n - 1):
        if turn[i] == 0.0:
            c[i] = speed
        else:
            c[i] = _bisect_max(lambda v, i=i: BLEND_DEV * blend_T(i, v) * v * turn[i]
                               <= tolerance, 0.0, speed)

    def seg_ok(i: int, a: float, b: float) -> bool:
        return blend_len(i, a) + blend_len(i + 1, b) + trans_len(a, b) <= L[i]

    def lower(i: int, hi_first: bool) -> None:
        """Make segment i fit by lowering the faster end, then the other if need be."""
        j, k = (i, i + 1) if hi_first else (i + 1, i)

        def ok_j(v: float) -> bool:
            return seg_ok(i, v, c[i + 1]) if j == i else seg_ok(i, c[i], v)

        if not ok_j(0.0):
            c[j] = 0.0

            def ok_k(v: float) -> bool:
                return seg_ok(i, c[i], v) if k == i + 1 else seg_ok(i, v, c[i + 1])

            c[k] = _bisect_max(ok_k, 0.0, c[k])
        else:
            c[j] = _bisect_max(ok_j, 0.0, c[j])

    for _ in range(4 * n + 10):                      # lower corner speeds until all fit
        changed = False
        for i in range(n - 1):
            if not seg_ok(i, c[i], c[i + 1]):
                lower(i, c[i] >= c[i + 1])
                changed = True
        if not changed:
            break
    rows: list[list[float]] = []
    t = 0.0
    for i in range(n - 1):
        ux, uy = U[i]
        a, b = c[i], c[i + 1]
        s0 = blend_len(i, a)
        avail = L[i] - s0 - blend_len(i + 1, b)
        vc = _bisect_max(lambda v, a=a, b=b, avail=avail: trans_len(a, v) + trans_len(v, b)
                         <= avail, max(a, b), speed)
        cruise = avail - trans_len(a, vc) - trans_len(vc, b)
        s = s0
        for v_from, v_to in ((a, vc), (None, None), (vc, b)):
            p0 = (pts[i][0] + ux * s, pts[i][1] + uy * s)
            if v_from is None:
                if cruise > 0.0 and vc > 0.0:
                    T = cruise / vc
                    rows.append(_const_velocity_row(t, T, p0, (vc * ux, vc * uy)))
                    t += T
                    s += cruise
                continue
            T = _transition_time(abs(v_to - v_from), lim)
            if T > 0.0:
                dv = v_to - v_from
                rows.append(_transition_row(t, T, p0, (v_from * ux, v_from * uy),
                                            (dv * ux, dv * uy)))
                t += T
                s += trans_len(v_from, v_to)
        if i + 1 < n - 1 and b > 0.0:                # corner blend at point i + 1
            T = blend_T(i + 1, b)
            un = U[i + 1]
            if T > 0.0:
                p0 = (pts[i + 1][0] - ux * 0.5 * b * T, pts[i + 1][1] - uy * 0.5 * b * T)
                rows.append(_transition_row(t, T, p0, (b * ux, b * uy),
                                            (b * (un[0] - ux), b * (un[1] - uy))))
                t += T
    rows.append(_const_velocity_row(t, math.inf, pts[-1], (0.0, 0.0)))
    return np.ascontiguousarray(np.array(rows, dtype=np.float64))


def _thomas(sub: list[float], diag: list[float], sup: list[float], rhs: list[float]
            ) -> list[float]:
    """Tridiagonal solve in a fixed order (forward elimination, back substitution)."""
    n = len(diag)
    cp, dp = [0.0] * n, [0.0] * n
    cp[0], dp[0] = sup[0] / diag[0], rhs[0] / diag[0]
    for i in range(1, n):
        m = diag[i] - sub[i] * cp[i - 1]
        cp[i] = sup[i] / m if i < n - 1 else 0.0
        dp[i] = (rhs[i] - sub[i] * dp[i - 1]) / m
    x = [0.0] * n
    x[-1] = dp[-1]
    for i in range(n - 2, -1, -1):
        x[i] = dp[i] - cp[i] * x[i + 1]
    return x


def _clamped_second_derivatives(t: list[float], y: list[float]) -> list[float]:
    """Second derivatives at the knots of the cubic spline with zero end slopes."""
    n = len(t)
    h = [t[i + 1] - t[i] for i in range(n - 1)]
    sub, diag, sup, rhs = [0.0] * n, [0.0] * n, [0.0] * n, [0.0] * n
    diag[0], sup[0] = 2.0 * h[0], h[0]
    rhs[0] = 6.0 * ((y[1] - y[0]) / h[0])
    for i in range(1, n - 1):
        sub[i], diag[i], sup[i] = h[i - 1], 2.0 * (h[i - 1] + h[i]), h[i]
        rhs[i] = 6.0 * ((y[i + 1] - y[i]) / h[i] - (y[i] - y[i - 1]) / h[i - 1])
    sub[n - 1], diag[n - 1] = h[n - 2], 2.0 * h[n - 2]
    rhs[n - 1] = 6.0 * (0.0 - (y[n - 1] - y[n - 2]) / h[n - 2])
    return _thomas(sub, diag, sup, rhs)


def spline_pieces(t: list[float], x: list[float], y: list[float], lim: ResolvedLimits,
                  where: str = "reference.file") -> np.ndarray:
    """Piece table of the clamped cubic spline through ``(t_k, x_k, y_k)`` (at rest at both
    ends), then held; refused (:class:`ConfigError` naming the row) where it exceeds ``lim``."""
    n = len(t)
    for k in range(n - 1):                           # a jump: faster than the limit on average
        v = math.hypot(x[k + 1] - x[k], y[k + 1] - y[k]) / (t[k + 1] - t[k])
        if v > lim.speed:
            raise ConfigError(f"{where}: rows {k + 1}-{k + 2} (t = {t[k]:.3f}-{t[k + 1]:.3f} s): "
                              f"a jump, {v:.3g} m/s on average, above the speed limit "
                              f"{lim.speed:.3g} m/s")
    Mx, My = _clamped_second_derivatives(t, x), _clamped_second_derivatives(t, y)
    rows = []
    for k in range(n - 1):
        h = t[k + 1] - t[k]
        row = [t[k], h]
        for yy, M in ((x, Mx), (y, My)):
            c1 = (yy[k + 1] - yy[k]) / h - h * (2.0 * M[k] + M[k + 1]) / 6.0
            row += [yy[k], c1, 0.5 * M[k], (M[k + 1] - M[k]) / (6.0 * h), 0.0]
        rows.append(row)
        # limits on this piece: speed sampled, acceleration at the knots (linear), jerk const
        out = np.empty(15)
        tab = np.array([row], dtype=np.float64)
        vmax, amax = 0.0, 0.0
        for j in range(9):
            pieces_eval(t[k] + h * j / 8.0, tab, out)
            vmax = max(vmax, math.hypot(out[5], out[6]))
            amax = max(amax, math.hypot(out[10], out[11]))
        jerk = 6.0 * math.hypot(row[5], row[10])
        at = f"{where}: rows {k + 1}-{k + 2} (t = {t[k]:.3f}-{t[k + 1]:.3f} s)"
        if vmax > lim.speed * (1 + 1e-9):
            raise ConfigError(f"{at}: speed {vmax:.3g} m/s exceeds the limit {lim.speed:.3g} m/s")
        if amax > lim.acc * (1 + 1e-9):
            raise ConfigError(f"{at}: acceleration {amax:.3g} m/s^2 exceeds the limit "
                              f"{lim.acc:.3g} m/s^2")
        if jerk > lim.jerk * (1 + 1e-9):
            raise ConfigError(f"{at}: jerk {jerk:.3g} m/s^3 exceeds the limit "
                              f"{lim.jerk:.3g} m/s^3")
    rows.append(_const_velocity_row(t[-1], math.inf, (x[-1], y[-1]), (0.0, 0.0)))
    return np.ascontiguousarray(np.array(rows, dtype=np.float64))
