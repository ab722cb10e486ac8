"""The paper's circle (Section IV-C) in closed form, all five contact coordinates, any ``t``.

The circle is ``x_r' = A(x_r) omega_r`` (eq. 1) with ``omega_r = amp (cos(c t), -sin(c t), 0)``.
:class:`~firmware_py.control.reference.RollingReference` integrates it once onto a table,
which ends (``1.05 duration_s + 1 s``); the paper's ball law keeps that table (its
reproduction is pinned to it). The robot law and everything that evaluates it against its
reference (the simulator's error, the bench's reports) use this closed form instead:

* position rows: ``p_r = p_0 + (R amp / c) (cos(c t) - 1, -sin(c t))``
  (:func:`~firmware_py.control.ball_robot_kernels.circle_position_eval`, the law's own);
* orientation: ``omega_r = amp Rz(-c t) e_x``, so with ``R_r = Rz(-c t) Q``,
  ``R_r' = hat(omega_r) R_r`` becomes ``Q' = hat(w) Q``, ``w = (amp, 0, c)``:

      R_r(t) = Rz(-c t) Exp(t w) R_0,      R_0 = chart_to_matrix(x0[2:5])

  (Rodrigues, with ``1 - cos = 2 sin^2(theta/2)``), and the chart rows are those of ``R_r``
  (:func:`~firmware_py.model.kinematics.matrix_to_chart`) taken relative to the start's,
  ``x0 + wrap(chart(R_r(t)) - chart(R_0))``, so the row at ``t = 0`` is ``x0`` itself
  (no round trip through the rotation) and ``u_o``, ``psi`` are wrapped to ``x0 +- pi``;
* ``x_r' = A(x_r) omega_r`` and ``x_r'' = A' omega_r + A omega_r'`` exactly, as the table's
  evaluation does.

Fixed-order scalar arithmetic and libm ``sin``/``cos``/``atan2`` only (no BLAS): the same
bits on every machine with the same libm. Agrees with the integrated table to 3e-10 rad over
630 s (``tests/control/test_circle_reference.py``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from firmware_py.control.ball_robot_kernels import circle_position_eval
from firmware_py.control.reference import contact_matrix_dot
from firmware_py.model.kinematics import (
    chart_to_matrix,
    contact_matrix,
    contact_rates,
    matrix_to_chart,
    wrap_angle,
)

__all__ = ["CircleReference", "circle_eval", "circle_rotation"]


@njit(cache=True)
def circle_rotation(t: float, amp: float, rate: float, R0: np.ndarray) -> np.ndarray:
    """``R_r(t) = Rz(-rate t) Exp(t (amp, 0, rate)) R_0`` (3, 3), the reference shell's
    rotation (body -> world) under ``omega_r = amp (cos(rate t), -sin(rate t), 0)``."""
    W = math.sqrt(amp * amp + rate * rate)
    E = np.zeros((3, 3))
    E[0, 0], E[1, 1], E[2, 2] = 1.0, 1.0, 1.0
    if W > 0.0:
        kx, kz = amp / W, rate / W                   # unit axis (kx, 0, kz)
        th = t * W
        s, h = math.sin(th), math.sin(0.5 * th)
        v = 2.0 * h * h                              # 1 - cos(th)
        # Rodrigues I + s K + v K^2 with K = hat(kx, 0, kz)
        E[0, 0] = 1.0 - v * kz * kz
        E[0, 1] = -s * kz
        E[0, 2] = v * kx * kz
        E[1, 0] = s * kz
        E[1, 1] = 1.0 - v
        E[1, 2] = -s * kx
        E[2, 0] = v * kx * kz
        E[2, 1] = s * kx
        E[2, 2] = 1.0 - v * kx * kx
    cz, sz = math.cos(rate * t), -math.sin(rate * t)
    # Rz(-rate t) E, then times R_0; explicit sums in a fixed order
    F = np.empty((3, 3))
    for j in range(3):
        F[0, j] = cz * E[0, j] - sz * E[1, j]
        F[1, j] = sz * E[0, j] + cz * E[1, j]
        F[2, j] = E[2, j]
    out = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            out[i, j] = F[i, 0] * R0[0, j] + F[i, 1] * R0[1, j] + F[i, 2] * R0[2, j]
    return out


@njit(cache=True)
def circle_eval(t: float, amp: float, rate: float, R: float, x0: np.ndarray, R0: np.ndarray,
                c0: np.ndarray, out: np.ndarray) -> None:
    """Fill ``out (15,) = (x_r, x_r', x_r'')`` of the circle at ``t`` (closed form, module
    docstring). ``x0`` the start row (5,), ``R0``/``c0`` its rotation and chart."""
    circle_position_eval(t, amp, rate, R, x0[0], x0[1], out)
    c = matrix_to_chart(circle_rotation(t, amp, rate, R0))
    x = np.empty(5)
    x[0], x[1] = out[0], out[1]
    x[2] = x0[2] + wrap_angle(c[0] - c0[0])
    x[3] = x0[3] + (c[1] - c0[1])
    x[4] = x0[4] + wrap_angle(c[2] - c0[2])
    cr, sr = math.cos(rate * t), math.sin(rate * t)
    w = np.array([amp * cr, -amp * sr, 0.0])
    dw = np.array([-amp * rate * sr, -amp * rate * cr, 0.0])
    dx = contact_rates(x, w, R)
    A = contact_matrix(x, R)
    dA = contact_matrix_dot(x, dx, R)
    for j in range(2, 5):
        out[j] = x[j]
        out[5 + j] = dx[j]
        acc = 0.0
        for k in range(3):
            acc += dA[j, k] * w[k] + A[j, k] * dw[k]
        out[10 + j] = acc


class CircleReference:
    """The ball's circle reference for the robot law: rows ``(x_r(5), x_r'(5), x_r''(5))``
    for any ``t >= 0`` (no table, no horizon; ``t_end`` is ``inf``)."""

    n_ref = 15
    t_end = math.inf

    def __init__(self, R: float, x0: tuple[float, ...] = (0.0,) * 5, omega_amp: float = 1.0,
                 omega_rate: float = math.pi / 10.0) -> None:
        self.R, self.amp, self.rate = float(R), float(omega_amp), float(omega_rate)
        self.x0 = np.ascontiguousarray(np.asarray(x0, dtype=float).reshape(5))
        if not np.all(np.isfinite(self.x0)):
            raise ValueError(f"reference.x0: not finite: {tuple(self.x0)}")
        self.R0 = chart_to_matrix(float(self.x0[2]), float(self.x0[3]), float(self.x0[4]))
        self.c0 = matrix_to_chart(self.R0)

    @property
    def start(self) -> tuple[float, float]:
        """Start of the centre, ``x0[0:2]`` [m]."""
        return float(self.x0[0]), float(self.x0[1])

    @property
    def period_s(self) -> float | None:
        """Period of the reference's rate (and of its position) [s]."""
        return 2.0 * math.pi / abs(self.rate) if self.rate != 0.0 else None

    def at(self, t: float) -> np.ndarray:
        out = np.empty(15)
        circle_eval(float(t), self.amp, self.rate, self.R, self.x0, self.R0, self.c0, out)
        return out

    def sample(self, times: np.ndarray) -> np.ndarray:
        return np.array([self.at(float(t)) for t in np.asarray(times, dtype=float)])
