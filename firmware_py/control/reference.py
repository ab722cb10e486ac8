"""Reference trajectories of the hoop (Figs 3-4) and the ball (Figs 5-6).

* :class:`QuinticRestToRest`: ``s_r`` rest-to-rest from ``start`` to ``stop`` in ``T``, then
  held. The paper takes ``s_r`` from its motion planner [24] and does not print it; the quintic
  with zero end velocity and acceleration is this project's stand-in (MODEL.md §1).
* :class:`RollingReference`: ``x_r' = A(x_r) omega_r`` (eq. 1) with
  ``omega_r = amp (cos(rate t), -sin(rate t), 0)`` (Section IV-C), integrated once (DOP853,
  rtol 1e-12) onto a 1 ms grid and evaluated by cubic Hermite interpolation; ``x_r'`` and
  ``x_r''`` are then evaluated exactly from the interpolated ``x_r`` (eq. 1 and its derivative),
  so the law needs no numerical differentiation.

Rows: hoop ``(s_r, s_r', s_r'')``; ball ``(x_r(5), x_r'(5), x_r''(5))``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from firmware_py.model.kinematics import contact_matrix, contact_rates

__all__ = ["QuinticRestToRest", "RollingReference", "quintic_eval", "rolling_eval",
           "contact_matrix_dot", "reference_from_config"]


@njit(cache=True)
def quintic_eval(t: float, start: float, stop: float, T: float, out: np.ndarray) -> None:
    """``out = (s_r, s_r', s_r'')`` of the quintic ``10 u^3 - 15 u^4 + 6 u^5``, ``u = t/T``."""
    d = stop - start
    if t <= 0.0:
        out[0], out[1], out[2] = start, 0.0, 0.0
        return
    if t >= T:
        out[0], out[1], out[2] = stop, 0.0, 0.0
        return
    u = t / T
    out[0] = start + d * u**3 * (10.0 - 15.0 * u + 6.0 * u * u)
    out[1] = d * 30.0 * u * u * (1.0 - u) ** 2 / T
    out[2] = d * 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / (T * T)


class QuinticRestToRest:
    """Hoop reference ``s_r(t)`` (3 values per row: s_r [m], s_r' [m/s], s_r'' [m/s^2])."""

    n_ref = 3

    def __init__(self, start: float = 0.0, stop: float = 1.0, duration_s: float = 5.0) -> None:
        self.start, self.stop, self.duration_s = float(start), float(stop), float(duration_s)

    def at(self, t: float) -> np.ndarray:
        out = np.empty(3)
        quintic_eval(t, self.start, self.stop, self.duration_s, out)
        return out

    def sample(self, times: np.ndarray) -> np.ndarray:
        return np.array([self.at(float(t)) for t in np.asarray(times, dtype=float)])


@njit(cache=True)
def contact_matrix_dot(x: np.ndarray, xdot: np.ndarray, R: float) -> np.ndarray:
    """``d A(x) / dt`` for eq. (1) along ``x' = xdot`` (A depends on v_o = x[3], psi = x[4])."""
    sp, cp = math.sin(x[4]), math.cos(x[4])
    cv, sv = math.cos(x[3]), math.sin(x[3])
    dv, dp = xdot[3], xdot[4]
    tv = sv / cv
    sec2 = 1.0 / (cv * cv)
    dA = np.zeros((5, 3))
    # row 2: -sp/cv, -cp/cv
    dA[2, 0] = -(cp * dp) / cv - sp * sv * sec2 * dv
    dA[2, 1] = (sp * dp) / cv - cp * sv * sec2 * dv
    # row 3: -cp, sp
    dA[3, 0] = sp * dp
    dA[3, 1] = cp * dp
    # row 4: -sp tv, -cp tv
    dA[4, 0] = -cp * dp * tv - sp * sec2 * dv
    dA[4, 1] = sp * dp * tv - cp * sec2 * dv
    return dA


@njit(cache=True)
def rolling_eval(t: float, h: float, kx: np.ndarray, kdx: np.ndarray, amp: float,
                 rate: float, R: float, out: np.ndarray) -> None:
    """Fill ``out (15,) = (x_r, x_r', x_r'')`` of the rolling reference at ``t``.

    kx, kdx : (n, 5) knots of x_r and x_r' on the grid ``k h``; Hermite interpolation in between.
    Outside the tabulated span ``[0, (n - 1) h]`` the reference is undefined: ``out`` is filled
    with NaN, so a law fed by it faults as non-finite instead of tracking an extrapolated cubic.
    """
    n = kx.shape[0]
    if not (0.0 <= t <= (n - 1) * h):
        for j in range(15):
            out[j] = math.nan
        return
    i = int(math.floor(t / h))
    if i < 0:
        i = 0
    if i > n - 2:
        i = n - 2
    s = (t - i * h) / h
    h00 = 2 * s**3 - 3 * s * s + 1
    h10 = s**3 - 2 * s * s + s
    h01 = -2 * s**3 + 3 * s * s
    h11 = s**3 - s * s
    x = np.empty(5)
    for j in range(5):
        x[j] = (h00 * kx[i, j] + h10 * h * kdx[i, j] + h01 * kx[i + 1, j]
                + h11 * h * kdx[i + 1, j])
    c, sn = math.cos(rate * t), math.sin(rate * t)
    w = np.array([amp * c, -amp * sn, 0.0])
    dw = np.array([-amp * rate * sn, -amp * rate * c, 0.0])
    dx = contact_rates(x, w, R)
    A = contact_matrix(x, R)
    dA = contact_matrix_dot(x, dx, R)
    for j in range(5):
        out[j] = x[j]
        out[5 + j] = dx[j]
        acc = 0.0
        for k in range(3):
            acc += dA[j, k] * w[k] + A[j, k] * dw[k]
        out[10 + j] = acc


class RollingReference:
    """Ball reference (Section IV-C): rows ``(x_r(5), x_r'(5), x_r''(5))``."""

    n_ref = 15

    def __init__(self, R: float, x0: tuple[float, ...] = (0.0,) * 5, omega_amp: float = 1.0,
                 omega_rate: float = math.pi / 10.0, duration_s: float = 20.0,
                 grid_s: float = 1e-3) -> None:
        self.R, self.amp, self.rate, self.h = float(R), float(omega_amp), float(omega_rate), grid_s
        t_end = duration_s * 1.05 + 1.0
        n = int(math.ceil(t_end / grid_s)) + 1
        grid = np.arange(n) * grid_s

        def rhs(t: float, x: np.ndarray) -> np.ndarray:
            w = np.array([self.amp * math.cos(self.rate * t), -self.amp * math.sin(self.rate * t),
                          0.0])
            return contact_rates(x, w, self.R)

        # imported here: scipy.integrate (with scipy.optimize and scipy.sparse under it) is a
        # quarter of the robot controller's import, and only the paper's ball law needs it
        from scipy.integrate import solve_ivp

        sol = solve_ivp(rhs, (0.0, grid[-1]), np.asarray(x0, dtype=float), method="DOP853",
                        t_eval=grid, rtol=1e-12, atol=1e-12)
        self.kx = np.ascontiguousarray(sol.y.T)
        self.kdx = np.ascontiguousarray(np.array([rhs(t, x) for t, x in zip(grid, self.kx,
                                                                            strict=True)]))

    @property
    def t_end(self) -> float:
        """Last time the reference is tabulated for [s]; beyond it ``at`` returns NaN."""
        return (self.kx.shape[0] - 1) * self.h

    def at(self, t: float) -> np.ndarray:
        out = np.empty(15)
        rolling_eval(t, self.h, self.kx, self.kdx, self.amp, self.rate, self.R, out)
        return out

    def sample(self, times: np.ndarray) -> np.ndarray:
        return np.array([self.at(float(t)) for t in np.asarray(times, dtype=float)])


def reference_from_config(cfg, system: str, R: float, duration_s: float):
    """Reference object of a ``ReferenceConfig`` for ``system``; ``R`` the model's radius."""
    if system == "hoop":
        if cfg.kind != "quintic":
            raise ValueError(f"reference.kind: {cfg.kind!r} is not a hoop reference")
        return QuinticRestToRest(cfg.start, cfg.stop, cfg.duration_s)
    if cfg.kind not in ("rolling", "circle"):
        raise ValueError(f"reference.kind: {cfg.kind!r} is not a ball reference")
    return RollingReference(R, cfg.x0, cfg.omega_amp, cfg.omega_rate, duration_s)
