"""numba evaluation of the planar path references (firmware_py.control.paths) for the ball
robot law: position ``p_r``, ``p_r'`` and ``p_r''`` into the rows 0-1, 5-6 and 10-11 of a
(15,) reference row, exactly, for any ``t`` (no horizon).

* :func:`pieces_eval`: a table of polynomial pieces in local time ``tau = t - t0``,
  ``p(tau) = c0 + c1 tau + c2 tau^2 + c3 tau^3 + c4 tau^4`` per axis (Horner), rows
  ``[t0, T, cx0..cx4, cy0..cy4]`` sorted by ``t0``; the last row is the hold (zero
  velocity) of the end point. Only +, -, * and /: the same bits on every IEEE-754 machine.
* :func:`lemniscate_eval`: the lemniscate of Gerono ``p = p0 + a (sin th, sin(2 th)/2)``
  with ``th = w S(t)``, ``S`` a smooth start (``S' = 3 s^2 - 2 s^3``, ``s = t / T_r``, for
  ``t < T_r``, then ``S' = 1``): closed form, like the circle.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["N_PIECE_COLS", "circle_position_eval", "lemniscate_eval", "pieces_eval",
           "reference_position_eval", "smooth_start"]

N_PIECE_COLS = 12  # t0, T, cx0..cx4, cy0..cy4


@njit(cache=True)
def _find_piece(t: float, tab: np.ndarray) -> int:
    """Index of the last row with ``t0 <= t`` (0 when ``t`` is before the first)."""
    lo, hi = 0, tab.shape[0] - 1
    if t <= tab[0, 0]:
        return 0
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if tab[mid, 0] <= t:
            lo = mid
        else:
            hi = mid - 1
    return lo


@njit(cache=True)
def pieces_eval(t: float, tab: np.ndarray, out: np.ndarray) -> None:
    """Position, velocity, acceleration of the piece table at ``t`` into ``out`` (15,)."""
    for j in range(15):
        out[j] = 0.0
    i = _find_piece(t, tab)
    tau = t - tab[i, 0]
    if tau < 0.0:
        tau = 0.0
    for ax in range(2):
        c0 = tab[i, 2 + 5 * ax]
        c1 = tab[i, 3 + 5 * ax]
        c2 = tab[i, 4 + 5 * ax]
        c3 = tab[i, 5 + 5 * ax]
        c4 = tab[i, 6 + 5 * ax]
        out[ax] = (((c4 * tau + c3) * tau + c2) * tau + c1) * tau + c0
        out[5 + ax] = ((4.0 * c4 * tau + 3.0 * c3) * tau + 2.0 * c2) * tau + c1
        out[10 + ax] = (12.0 * c4 * tau + 6.0 * c3) * tau + 2.0 * c2


@njit(cache=True)
def smooth_start(t: float, Tr: float) -> tuple[float, float, float]:
    """``(S, S', S'')`` of the smooth start: ``S' = 3 s^2 - 2 s^3`` (``s = t/T_r``) up to
    ``T_r``, then ``S = t - T_r / 2``; ``S(0) = S'(0) = S''(0) = 0``."""
    if t <= 0.0:
        return 0.0, 0.0, 0.0
    if t >= Tr:
        return t - 0.5 * Tr, 1.0, 0.0
    s = t / Tr
    return Tr * s * s * s * (1.0 - 0.5 * s), s * s * (3.0 - 2.0 * s), 6.0 * s * (1.0 - s) / Tr


@njit(cache=True)
def lemniscate_eval(t: float, rp: np.ndarray, out: np.ndarray) -> None:
    """Lemniscate of Gerono, ``rp = [a, w, T_r, u0, v0]``, into ``out`` (15,) (module doc)."""
    for j in range(15):
        out[j] = 0.0
    a, w, Tr, u0, v0 = rp[0], rp[1], rp[2], rp[3], rp[4]
    S, dS, ddS = smooth_start(t, Tr)
    th, dth, ddth = w * S, w * dS, w * ddS
    c1, s1 = math.cos(th), math.sin(th)
    c2, s2 = math.cos(2.0 * th), math.sin(2.0 * th)
    out[0] = u0 + a * s1
    out[1] = v0 + 0.5 * a * s2
    out[5] = a * c1 * dth
    out[6] = a * c2 * dth
    out[10] = -a * s1 * dth * dth + a * c1 * ddth
    out[11] = -2.0 * a * s2 * dth * dth + a * c2 * ddth


@njit(cache=True)
def circle_position_eval(t: float, amp: float, rate: float, R: float, u0: float, v0: float,
                         out: np.ndarray) -> None:
    """Position rows of the rolling reference in closed form, into a (15,) reference row.

    The rows ``u_b, v_b`` of eq. (1) do not involve the chart: with
    ``omega_r = amp (cos(rate t), -sin(rate t), 0)``, ``p_r' = R amp (-sin(rate t), -cos(rate t))``
    and ``p_r = p_0 + (R amp / rate) (cos(rate t) - 1, -sin(rate t))``. Exact for any ``t``
    (a tabulated reference ends with its table); the chart rows of ``out`` are set to 0.
    """
    for j in range(15):
        out[j] = 0.0
    c, s = math.cos(rate * t), math.sin(rate * t)
    k = R * amp
    if rate != 0.0:
        out[0] = u0 + k / rate * (c - 1.0)
        out[1] = v0 - k / rate * s
    else:
        out[0] = u0
        out[1] = v0 - k * t
    out[5] = -k * s
    out[6] = -k * c
    out[10] = -k * rate * c
    out[11] = k * rate * s


@njit(cache=True)
def reference_position_eval(t: float, rkind: int, rp: np.ndarray, rtab: np.ndarray,
                            out: np.ndarray) -> None:
    """Position rows of the law's reference at ``t`` from its data: ``rkind`` 0 the circle
    (:func:`circle_position_eval`, ``rp = [amp, rate, R, u0, v0]``), 1 the lemniscate
    (``rp``, :func:`~firmware_py.control.path_kernels.lemniscate_eval`), 2 a table of
    polynomial pieces (``rtab``, :func:`~firmware_py.control.path_kernels.pieces_eval`)."""
    if rkind == 0:
        circle_position_eval(t, rp[0], rp[1], rp[2], rp[3], rp[4], out)
    elif rkind == 1:
        lemniscate_eval(t, rp, out)
    else:
        pieces_eval(t, rtab, out)
