"""Pluggable FAT basis functions phi_i(t) of eqs. (12), (25), (35) and their time derivatives.

The paper uses ``t^i`` (i = 0..N). That basis grows without bound: the update law
``dhat_i' = e_w t^i`` (16) becomes a time-growing gain, and on a robot that runs for hours it
overflows. The bounded families here keep every |phi_i| <= 1:

* ``polynomial`` (code 0): ``t_c^i`` with ``t_c = min(t, param)`` (``param = inf``: the paper).
* ``chebyshev`` (code 1): ``T_i(x(t))`` with ``x`` a triangle wave of half-period ``param`` s,
  running -1 -> 1 -> -1; reflecting (not wrapping) keeps the approximant continuous.
* ``fourier`` (code 2): ``1, cos(k w t), sin(k w t)`` for k = 1..N, ``w = 2 pi / param``.

All kernels are ``numba.njit`` so the law hot paths can call them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from firmware_py.config.law import BASIS_CODES, BasisConfig

__all__ = ["BASIS_CODES", "BasisConfig", "basis_eval", "fourier_phase_eval", "n_basis",
           "basis_values"]


@njit(cache=True)
def n_basis(kind: int, order: int) -> int:
    """Number of basis functions for family ``kind`` of order ``order``."""
    if kind == 2:
        return 2 * order + 1
    return order + 1


@njit(cache=True)
def basis_eval(kind: int, order: int, param: float, t: float,
               phi: np.ndarray, dphi: np.ndarray) -> None:
    """Fill ``phi[i] = phi_i(t)`` and ``dphi[i] = d phi_i / dt`` (see module docstring)."""
    n = n_basis(kind, order)
    if kind == 0:
        tc = t
        slope = 1.0
        if t > param:
            tc = param
            slope = 0.0
        p = 1.0
        for i in range(n):
            phi[i] = p
            dphi[i] = i * tc ** (i - 1) * slope if i > 0 else 0.0
            p *= tc
    elif kind == 1:
        period = 2.0 * param
        r = t - period * math.floor(t / period)
        if r < param:
            x = -1.0 + 2.0 * r / param
            dx = 2.0 / param
        else:
            x = 3.0 - 2.0 * r / param
            dx = -2.0 / param
        # T_0 = 1, T_1 = x, T_{i+1} = 2 x T_i - T_{i-1}; derivative by the same recurrence
        t0, t1 = 1.0, x
        d0, d1 = 0.0, 1.0
        phi[0] = 1.0
        dphi[0] = 0.0
        if n > 1:
            phi[1] = x
            dphi[1] = dx
        for i in range(2, n):
            t2 = 2.0 * x * t1 - t0
            d2 = 2.0 * t1 + 2.0 * x * d1 - d0
            phi[i] = t2
            dphi[i] = d2 * dx
            t0, t1, d0, d1 = t1, t2, d1, d2
    else:
        w = 2.0 * math.pi / param
        phi[0] = 1.0
        dphi[0] = 0.0
        for k in range(1, order + 1):
            c = math.cos(k * w * t)
            s = math.sin(k * w * t)
            phi[2 * k - 1] = c
            phi[2 * k] = s
            dphi[2 * k - 1] = -k * w * s
            dphi[2 * k] = k * w * c


@njit(cache=True)
def fourier_phase_eval(order: int, theta: float, w: float, phi: np.ndarray,
                       dphi: np.ndarray) -> None:
    """The Fourier basis on an integrated phase: ``1, cos(k theta), sin(k theta)`` with
    ``theta' = w`` (a learnt frequency, firmware_py.control.frequency); ``theta = w t`` with a
    constant ``w`` is the fixed ``fourier`` family."""
    phi[0] = 1.0
    dphi[0] = 0.0
    for k in range(1, order + 1):
        c = math.cos(k * theta)
        s = math.sin(k * theta)
        phi[2 * k - 1] = c
        phi[2 * k] = s
        dphi[2 * k - 1] = -k * w * s
        dphi[2 * k] = k * w * c


def basis_values(cfg: BasisConfig, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised convenience for plots/tests: ``(phi, dphi)`` of shape ``(len(times), size)``."""
    times = np.asarray(times, dtype=float)
    phi = np.empty((times.size, cfg.size))
    dphi = np.empty_like(phi)
    for j, t in enumerate(times):
        basis_eval(cfg.code, cfg.order, cfg.param, float(t), phi[j], dphi[j])
    return phi, dphi
