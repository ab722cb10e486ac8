"""The emulator's fine plant steps between two frame events in one compiled call.

Between two events (a sensor frame due, a command handled) the emulator steps its drives
and the plant on the grid ``k h``: per fine step ``[t, t1]`` each armed drive moves its
torque toward its (clamped) target by the exact first-order step of
:meth:`hil_bench.emulator.motors.MotorDrive.step`,
``tau += (1 - exp(-dt/lag)) (target - tau)`` (``tau = target`` without lag), and the plant
takes :func:`hil_bench.plant.ball.ball_plant_rk4`'s steps (:func:`~hil_bench.plant.ball.rk4_into`,
the state updated in place) over the step with that torque held, as
:meth:`hil_bench.plant.ball.BallPlant.advance` does. Why compiled: per fine step the two
drive calls, the plant wrapper and a kernel dispatch cost more in Python than the RK4
step itself.

This is the same arithmetic in the same order as the Python path
(:meth:`hil_bench.emulator.core.EmulatorCore._integrate`), which stays for what this
call does not cover: a watchdog deadline, a delayed command or a state change inside the
span, a slipping contact, other drive models. ``tests/emulator/test_fine_steps.py`` pins
the two against each other.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hil_bench.plant.ball import rk4_into

__all__ = ["fine_steps"]

_EPS = 1e-9


@njit(cache=True, error_model="numpy")
def fine_steps(y, t, t_end, released, t_release, plant_t, drv, par, tau, pv, ext, dist):
    """Step drives and plant from ``t`` to ``t_end`` [s] (emulator time) on the grid
    ``k h``; no watchdog deadline and no delayed command may fall inside the span.

    ``drv`` (5, n): row 0 the drives' torques (updated in place), row 1 their commands,
    row 2 whether each is in closed loop (1.0; else it gives zero torque and keeps its
    state), row 3 each one's clamp [N m], row 4 the factor from its torque to the joint's
    (1.0 for the native drives; a servo's direction times gear ratio); ``par`` =
    ``(h, lag)``: the fine step [s] and the time constant [s]; ``tau`` (n,) is left
    holding the joint torques of the last fine step.
    ``released``: the plant moves, its time being emulator time minus ``t_release``;
    ``plant_t`` its time now. ``y`` (13,), the plant state, is updated in place.
    Returns ``(plant_t, t)``: the plant time and the emulator time reached.
    """
    h, lag = par[0], par[1]
    n_drives = drv.shape[1]
    t_stop = t_end - _EPS
    # the RK4 scratch, once per span rather than once per fine step
    M = np.empty((5, 6))
    W = np.empty((8, 13))
    while t < t_stop:
        k = math.floor(t / h + _EPS) + 1
        t_grid = k * h
        t1 = t_grid if t_grid < t_end else t_end
        dt = t1 - t
        for j in range(n_drives):
            if drv[2, j] == 0.0:
                tau[j] = 0.0
                continue
            lim = drv[3, j]
            tgt = min(max(drv[1, j], -lim), lim)
            if lag > 0.0:
                drv[0, j] += (1.0 - math.exp(-dt / lag)) * (tgt - drv[0, j])
            else:
                drv[0, j] = tgt
            tau[j] = drv[4, j] * drv[0, j]
        if released:
            t_p = t1 - t_release
            span = t_p - plant_t
            if span > 0.0:
                n = max(1, math.ceil(span / dt - 1e-9))
                rk4_into(y, plant_t, tau[0], tau[1], span / n, n, pv, ext, dist, M, W)
                plant_t = t_p
        t = t1
    return plant_t, t
