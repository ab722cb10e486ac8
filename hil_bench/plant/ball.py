"""The ball plant as an object: a state, a time and a zero-order-hold ``advance``.

The equations and their compiled kernels are in :mod:`hil_bench.plant.ball_kernels`
(rolling) and :mod:`hil_bench.plant.slip` (friction-limited contact); this module picks
the one the plant's effects call for and re-exports the rolling kernels under the names
the bench imports them by.
"""

from __future__ import annotations

import math

import numpy as np

from firmware_py.model.params import BallParams
from hil_bench.plant.ball_kernels import (
    BALL_STATE_SIZE,
    IB_DQ,
    IB_OMEGA,
    IB_Q,
    IB_QUAT,
    IB_UB,
    IB_VB,
    ball_plant_accel,
    ball_plant_deriv,
    ball_plant_energy,
    ball_plant_params,
    ball_plant_power,
    ball_plant_rk4,
    energy_with_slip,
    rk4_into,
)
from hil_bench.plant.effects import PlantEffects, effects_vectors
from hil_bench.plant.slip import slip_deriv, slip_rk4

_F64 = np.dtype(np.float64)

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
    "BallPlant",
]


class BallPlant:
    """The ball plant with its effects: a state, a time and a ZOH ``advance``.

    Parameters
    ----------
    params : true parameters; effects : unmodelled effects; y0 : initial state (13,)
    (default: at rest, upright shell, pendulum down); t0 : initial time [s].
    """

    def __init__(self, params: BallParams, effects: PlantEffects | None = None,
                 y0: np.ndarray | None = None, t0: float = 0.0) -> None:
        self.params = params
        self.effects = effects if effects is not None else PlantEffects()
        self.pv = ball_plant_params(params)
        self.ext, self.dist = effects_vectors(self.effects, 3)
        if y0 is None:
            y0 = np.zeros(BALL_STATE_SIZE)
            y0[IB_QUAT] = 1.0
        y = np.array(y0, dtype=np.float64)
        if y.shape != (BALL_STATE_SIZE,):
            raise ValueError(f"ball plant state must have shape (13,), got {y.shape}")
        self.y = y
        self.t = float(t0)
        # friction-limited contact (hil_bench.plant.slip): the slip velocity s (2,) rides
        # beside the 13 states; without friction_mu the contact never slips and the
        # rolling kernel, with five unknowns instead of seven, is all it needs
        self.slips = self.effects.friction_mu is not None
        self._mu = float(self.effects.friction_mu) if self.slips else math.inf
        self._creep = float(self.effects.creep)
        self._ys = np.zeros(BALL_STATE_SIZE + 2)

    @property
    def slip_velocity(self) -> np.ndarray:
        """Horizontal slip velocity of the contact point (2,) [m/s] (zero while rolling)."""
        return self._ys[13:15].copy()

    def advance(self, t_end: float, tau: np.ndarray, dt: float = 5e-4) -> np.ndarray:
        """Integrate to ``t_end`` with constant ``tau`` (2,), steps of at most ``dt``."""
        span = t_end - self.t
        if span <= 0.0:
            return self.y
        n = max(1, math.ceil(span / dt - 1e-9))
        # the emulator hands in its own float64 buffer on every fine step: no conversion
        tau_arr = (tau if type(tau) is np.ndarray and tau.dtype is _F64
                   and tau.flags.c_contiguous else np.ascontiguousarray(tau, dtype=np.float64))
        if self.slips:
            ys = self._ys
            ys[:BALL_STATE_SIZE] = self.y
            self._ys = slip_rk4(ys, self.t, tau_arr, span / n, n, self.pv, self.ext,
                                self.dist, self._mu, self._creep)
            self.y = self._ys[:BALL_STATE_SIZE].copy()
        else:
            self.y = ball_plant_rk4(self.y, self.t, tau_arr, span / n, n, self.pv, self.ext,
                                    self.dist)
        self.t = float(t_end)
        return self.y

    def accel(self, tau: np.ndarray) -> np.ndarray:
        """``[omega'(3), q''(2), lambda]`` at the current state (for the IMU model)."""
        tau_arr = np.ascontiguousarray(tau, dtype=np.float64)
        if self.slips:
            return self._slip_accel(tau_arr)[0]
        return ball_plant_accel(self.y, self.t, tau_arr, self.pv, self.ext, self.dist)

    def centre_accel(self, tau: np.ndarray) -> np.ndarray:
        """World acceleration of the shell centre (3,) [m/s^2] at the current state (the
        rolling ``alpha x r`` unless the shell slips)."""
        tau_arr = np.ascontiguousarray(tau, dtype=np.float64)
        if self.slips:
            return self._slip_accel(tau_arr)[1]
        a = ball_plant_accel(self.y, self.t, tau_arr, self.pv, self.ext, self.dist)
        R = self.params.R
        return np.array([a[1] * R, -a[0] * R, 0.0])

    def _slip_accel(self, tau_arr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ys = self._ys
        ys[:BALL_STATE_SIZE] = self.y
        dy = np.empty(BALL_STATE_SIZE + 2)
        ac = np.empty(3)
        slip_deriv(ys, self.t, tau_arr[0], tau_arr[1], self.pv, self.ext, self.dist,
                   self._mu, self._creep, dy, ac)
        out = np.zeros(6)
        out[0:5] = (dy[6], dy[7], dy[8], dy[11], dy[12])
        return out, ac
