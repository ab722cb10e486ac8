"""The emulator's fine plant steps between two frame events in one compiled call.

Between two events (a sensor frame due, a command handled) the emulator steps its drives
and the plant on the grid ``k h``: per fine step ``[t, t1]`` each armed drive moves its
torque toward its (clamped) target by the exact first-order step of
:meth:`hil_bench.emulator.motors.MotorDrive.step`,
``tau += (1 - exp(-dt/lag)) (target - tau)`` (``tau = target`` without lag), and the plant
takes :func:`hil_bench.plant.ball.ball_plant_rk4` over the step with that torque held, as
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

from numba import njit

from hil_bench.plant.ball import ball_plant_rk4

__all__ = ["fine_steps"]

_EPS = 1e-9


@njit(cache=True, error_model="numpy")
def fine_steps(y, t, t_end, h, released, t_release, plant_t, torque, target, active,
               lim, lag, tau, pv, ext, dist):
    """Step drives and plant from ``t`` to ``t_end`` [s] (emulator time) on the grid
    ``k h``; no watchdog deadline and no delayed command may fall inside the span.

    ``torque`` (n,) the drives' torques (updated in place), ``target`` (n,) their
    commands, ``active`` (n,) whether each is in closed loop (else it gives zero torque
    and keeps its state), ``lim``/``lag`` the clamp [N m] and time constant [s]; ``tau``
    (n,) is left holding the torques of the last fine step. ``released``: the plant
    moves, its time being emulator time minus ``t_release``; ``plant_t`` its time now.
    Returns ``(y, plant_t, t)``: the plant state (a new array when it moved), the plant
    time and the emulator time reached.
    """
    n_drives = torque.shape[0]
    t_stop = t_end - _EPS
    while t < t_stop:
        k = math.floor(t / h + _EPS) + 1
        t_grid = k * h
        t1 = t_grid if t_grid < t_end else t_end
        dt = t1 - t
        for j in range(n_drives):
            if not active[j]:
                tau[j] = 0.0
                continue
            tgt = min(max(target[j], -lim), lim)
            if lag > 0.0:
                torque[j] += (1.0 - math.exp(-dt / lag)) * (tgt - torque[j])
            else:
                torque[j] = tgt
            tau[j] = torque[j]
        if released:
            t_p = t1 - t_release
            span = t_p - plant_t
            if span > 0.0:
                n = max(1, math.ceil(span / dt - 1e-9))
                y = ball_plant_rk4(y, plant_t, tau, span / n, n, pv, ext, dist)
                plant_t = t_p
        t = t1
    return y, plant_t, t
