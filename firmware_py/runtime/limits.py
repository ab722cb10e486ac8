"""Final torque clamp and slew-rate limit, applied after the law on every tick."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["TorqueLimiter", "limit_kernel"]


@njit(cache=True)
def limit_kernel(tau: np.ndarray, prev: np.ndarray, step: float, lim: float,
                 out: np.ndarray) -> None:
    """``out_i = clamp(min(max(tau_i, prev_i - step), prev_i + step), -lim, lim)``, then
    ``prev <- out`` (:class:`TorqueLimiter`); a non-finite sum of ``tau`` (in index
    order) is taken as a zero request. Ties keep the requested value."""
    s = 0.0
    for i in range(tau.shape[0]):
        s += tau[i]
    zero = not math.isfinite(s)
    nlim = -lim
    for i in range(tau.shape[0]):
        v = 0.0 if zero else tau[i]
        p = prev[i]
        lo, hi = p - step, p + step
        v = lo if lo > v else v
        v = hi if hi < v else v
        v = nlim if nlim > v else v
        out[i] = lim if lim < v else v
    for i in range(tau.shape[0]):
        prev[i] = out[i]


class TorqueLimiter:
    """Clamp ``|tau_i| <= tau_max`` and ``|tau_i - tau_prev_i| <= slew * dt``.

    The slew limit is applied first and the clamp last, so the output is always inside
    the clamp even when the previous output was not (e.g. after a limit change).
    A non-finite input is taken as a zero request (the core faults on it separately and
    sends zero at once: on a fault the slew limit is bypassed, see :meth:`reset`).

    Parameters
    ----------
    tau_max : float
        Torque clamp per joint [N m].
    slew : float
        Torque rate limit [N m/s].
    n : int
        Number of joints.
    """

    def __init__(self, tau_max: float, slew: float, n: int = 2) -> None:
        self.tau_max = float(tau_max)
        self.slew = float(slew)
        self._n = n
        #: the previous output (n,), updated in place by :func:`limit_kernel`; the core's
        #: law's compiled period (``control.ball_robot_period``) limits into it too
        self.prev = np.zeros(n)

    def reset(self) -> None:
        """Forget the previous output: the next step starts from zero torque."""
        self.prev[:] = 0.0

    def apply(self, tau: np.ndarray, dt: float) -> np.ndarray:
        """Return the limited torque, shape (n,), for the raw law torque ``tau`` [N m]."""
        values = np.ascontiguousarray(tau, dtype=np.float64)
        if values.shape != (self._n,):
            raise ValueError(f"torque: expected shape ({self._n},), got {values.shape}")
        out = np.empty(self._n)
        limit_kernel(values, self.prev, self.slew * dt, self.tau_max, out)
        return out
