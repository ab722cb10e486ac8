"""Final torque clamp and slew-rate limit, applied after the law on every tick."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["TorqueLimiter"]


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
        # the previous output as plain floats: for two joints several times cheaper than
        # numpy calls
        self._prev = [0.0] * n

    def reset(self) -> None:
        """Forget the previous output: the next step starts from zero torque."""
        self._prev = [0.0] * self._n

    def apply(self, tau: np.ndarray, dt: float) -> np.ndarray:
        """Return the limited torque, shape (n,), for the raw law torque ``tau`` [N m]."""
        values = tau.tolist() if type(tau) is np.ndarray else [float(v) for v in tau]
        if not math.isfinite(sum(values)):
            values = [0.0] * len(values)
        step = self.slew * dt
        lim = self.tau_max
        nlim = -lim
        out = []
        for v, p in zip(values, self._prev, strict=True):
            # min(max(v, p - step), p + step), then clamp: the same choices as the
            # builtins (ties keep v), as comparisons instead of four calls per joint
            lo, hi = p - step, p + step
            v = lo if lo > v else v
            v = hi if hi < v else v
            v = nlim if nlim > v else v
            out.append(lim if lim < v else v)
        self._prev = out
        return np.array(out)
