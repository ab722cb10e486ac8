"""A scripted operator offline: setpoints into the ball robot law on the true plant.

``run_setpoints(scenario, script, duration_s)`` closes the loop of ``hil_bench.sim`` (law at
``[sim] control_hz``, RK4 plant) with the reference of a
:class:`firmware_py.control.setpoint.SetpointGenerator` fed by ``script(t) -> (vx, vy) |
To(x, y, speed) | None``: a velocity, a target point, or nothing this period (so the
setpoint timeout can run out). Offline, without the bus (the HIL twin is
``hil_bench.hil.operator``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from firmware_py.control.ball_robot import BallRobotLaw
from firmware_py.control.setpoint import SetpointGenerator
from hil_bench.sim import build_law, make_adapter

__all__ = ["SetpointRun", "run_setpoints", "To", "Script"]


class To(NamedTuple):
    """A target point [m] of a script, at cruise ``speed`` [m/s] (0: the limit)."""

    x: float
    y: float
    speed: float = 0.0


Script = Callable[[float], "tuple[float, float] | To | None"]


@dataclass(frozen=True)
class SetpointRun:
    """Per control period: t, true position p (n, 2), reference p_r (n, 2) and p_r' (n, 2),
    generator state, torque (n, 2), pendulum angles q (n, 2); the generator's limits."""

    t: np.ndarray
    p: np.ndarray
    p_ref: np.ndarray
    v_ref: np.ndarray
    states: list[str]
    tau: np.ndarray
    q: np.ndarray
    limits: object
    faults: int


def run_setpoints(scenario, script: Script, duration_s: float, timeout_s: float = 0.3
                  ) -> SetpointRun:
    """Closed loop of ``scenario``'s ball robot law following ``script``'s setpoints."""
    base = build_law(scenario)
    start = base.reference.at(0.0)
    gen = SetpointGenerator((float(start[0]), float(start[1])), base.reference.limits,
                            base.dt, timeout_s)
    law = BallRobotLaw(base.pv, base.gv, gen.reference, base.dt, base.adaptive, base.bkind,
                       base.border, base.bparam)
    adapter = make_adapter(scenario)
    z = law.reset()
    y = adapter.initial(scenario.initial, gen.reference.at(0.0), law, z)
    n_sub = int(round(scenario.sim.plant_hz / scenario.sim.control_hz))
    n = int(round(duration_s / law.dt))
    t_, p, pr, vr, tau_, q, states = (np.empty(n), np.empty((n, 2)), np.empty((n, 2)),
                                      np.empty((n, 2)), np.empty((n, 2)), np.empty((n, 2)), [])
    faults = 0
    for k in range(n):
        t = k * law.dt
        sp = script(t)
        if isinstance(sp, To):
            gen.target(t, float(sp.x), float(sp.y), float(sp.speed))
        elif sp is not None:
            gen.command(t, float(sp[0]), float(sp[1]))
        gen.advance(t)
        tau, z, diag = law.step(t, adapter.measure(y), z)
        faults += int(diag[0] != 0)
        r = gen.reference.at(t)
        t_[k], p[k], pr[k], vr[k], tau_[k], q[k] = t, y[0:2], r[0:2], r[5:7], tau, y[9:11]
        states.append(gen.state)
        y = adapter.rk4(y, t, tau, law.dt / n_sub, n_sub)
    return SetpointRun(t_, p, pr, vr, states, tau_, q, gen.lim, faults)
