"""Live setpoints from an operator (a velocity, or a target point) -> a planar reference
within the path limits.

:class:`SetpointGenerator` keeps the reference state ``(p, p', p'')`` and, once per control
period, moves it toward the commanded velocity with the acceleration and jerk limits of the
paths (firmware_py.control.paths): the desired acceleration is on the switching curve

    a* = e / |e| min(a_max, sqrt(j_max |e|)),   e = v_cmd - p'

(following it brings ``e`` and ``p''`` to zero together at jerk ``j_max / 2``: half the
limit, so that ``p''``, which moves toward ``a*`` by at most ``j_max dt`` per period, can
stay on it in discrete time without overshooting the commanded speed). The period's motion
is the cubic ``p + p' tau + p'' tau^2 / 2 + J tau^3 / 6``, written as the single row of a
piece table the ball robot law evaluates (kind ``REF_PIECES``), so the law is unchanged.
When no setpoint arrives for ``timeout_s`` the command becomes zero: the robot brakes
within the limits to rest and the state is ``holding`` (not a fault); the next setpoint
resumes ``driving``.

A target point (:meth:`SetpointGenerator.target`) is a destination, not a dead-man command:
the reference brakes to rest as above if it is moving, then follows the rest-to-rest path
of :func:`firmware_py.control.path_plan.plan_waypoints` from there to the point at the
cruise speed asked for (within the limits), arrives at rest exactly on it and holds it
(``holding``). The timeout does not apply to it; a velocity setpoint cancels it (from the
path's state at that period, so the motion stays continuous in velocity and
acceleration). Each period the path's piece is re-expanded about the period's start into
the one-row table (exact: a quartic shifted in time).

Braking distance from a cruise at ``v`` (``p'' = 0``) after the timeout: the deceleration
rises at ``j_max`` to ``a = min(a_max, sqrt(2 v / (1/j_1 + 1/j_2)))``, holds, and falls at
``j_2 = j_max / 2`` (:func:`braking_distance`).
"""

from __future__ import annotations

import math

import numpy as np

from firmware_py.control.path_kernels import N_PIECE_COLS
from firmware_py.control.path_plan import plan_waypoints
from firmware_py.control.paths import REF_PIECES, PathReference, ResolvedLimits

__all__ = ["SetpointGenerator", "braking_distance", "HOLDING", "DRIVING", "BRAKING"]

HOLDING, DRIVING, BRAKING = "holding", "driving", "braking"


def braking_distance(v: float, lim: ResolvedLimits) -> float:
    """Distance [m] to rest from speed ``v`` at zero acceleration (module docstring)."""
    v = abs(v)
    j1, j2 = lim.jerk, 0.5 * lim.jerk
    a = min(lim.acc, math.sqrt(2.0 * v / (1.0 / j1 + 1.0 / j2)))
    if a == 0.0:
        return 0.0
    t1, t3 = a / j1, a / j2
    t2 = max(0.0, (v - 0.5 * a * a / j1 - 0.5 * a * a / j2) / a)
    d1 = v * t1 - j1 * t1 ** 3 / 6.0
    v1 = v - 0.5 * a * a / j1
    d2 = v1 * t2 - 0.5 * a * t2 * t2
    v2 = v1 - a * t2
    d3 = v2 * t3 - 0.5 * a * t3 * t3 + j2 * t3 ** 3 / 6.0
    return d1 + d2 + d3


class SetpointGenerator:
    """Setpoints (a velocity or a target point) -> reference (module docstring).
    ``reference`` is the :class:`PathReference` to give the law; its one-row table is
    rewritten in place."""

    def __init__(self, start: tuple[float, float], limits: ResolvedLimits, dt: float,
                 timeout_s: float = 0.3) -> None:
        self.lim, self.dt, self.timeout_s = limits, float(dt), float(timeout_s)
        self.start = (float(start[0]), float(start[1]))
        self.table = np.zeros((1, N_PIECE_COLS))
        self.reference = PathReference("setpoint", REF_PIECES, np.zeros(5), self.table, limits,
                                       math.inf)
        # once here, so that the period a first target point arrives in does not pay for
        # the first, cold call of the planner
        _shifted(plan_waypoints([(0.0, 0.0), (1.0, 0.0)], limits.speed, 0.0, limits), 0.1, 0)
        self.reset()

    def reset(self) -> None:
        """Back to the start, at rest, ``holding``, no setpoint (the run restarts at t = 0)."""
        self.p = list(self.start)
        self.v = [0.0, 0.0]
        self.a = [0.0, 0.0]
        self.cmd = [0.0, 0.0]
        self.t_cmd = -math.inf
        self.state = HOLDING
        self.goal: tuple[float, float, float] | None = None   # target x, y, cruise speed
        self._plan: np.ndarray | None = None
        self._plan_t0 = 0.0
        self._t: float | None = None
        self._write(0.0, [0.0, 0.0])

    def command(self, t: float, vx: float, vy: float) -> bool:
        """Take a velocity setpoint [m/s] received at ``t``; a non-finite one is refused
        (False), one above the speed limit is scaled onto it."""
        if not (math.isfinite(vx) and math.isfinite(vy)):
            return False
        n = math.hypot(vx, vy)
        s = self.lim.speed / n if n > self.lim.speed else 1.0
        self.cmd = [vx * s, vy * s]
        self.t_cmd = float(t)
        self.state = DRIVING
        self.goal, self._plan = None, None        # a velocity cancels a target point
        return True

    def target(self, t: float, x: float, y: float, speed: float = 0.0) -> bool:
        """Take a target point ``(x, y)`` [m] received at ``t``, to go to at ``speed``
        [m/s] (0, or above the speed limit: the limit). A non-finite point or speed, or
        a negative speed, is refused (False). The same target again changes nothing."""
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(speed)) \
                or speed < 0.0:
            return False
        cruise = self.lim.speed if speed == 0.0 or speed > self.lim.speed else float(speed)
        goal = (float(x), float(y), cruise)
        self.t_cmd = float(t)
        if goal != self.goal:
            self.goal, self._plan = goal, None     # planned from rest by :meth:`advance`
            self.cmd = [0.0, 0.0]
            self.state = DRIVING
        return True

    def advance(self, t: float) -> None:
        """Move the reference to ``t`` (the next control period) and plan the period after."""
        dt = self.dt
        if self._t is not None:
            tau = t - self._t
            J = [(self._a_next[k] - self.a[k]) / dt for k in range(2)]
            for k in range(2):
                self.p[k] += ((J[k] * tau / 6.0 + 0.5 * self.a[k]) * tau + self.v[k]) * tau
                self.v[k] += (0.5 * J[k] * tau + self.a[k]) * tau
                self.a[k] = self._a_next[k]
        self._t = float(t)
        if self.goal is not None:
            if (self._plan is None and self.v == [0.0, 0.0] and self.a == [0.0, 0.0]
                    and self._a_next == [0.0, 0.0]):
                self._start_plan(float(t))
            if self._plan is not None:
                self._follow_plan(float(t))
                return
        if self.state == DRIVING and self.goal is None and t - self.t_cmd > self.timeout_s:
            self.cmd = [0.0, 0.0]
            self.state = BRAKING
        e = [self.cmd[0] - self.v[0], self.cmd[1] - self.v[1]]
        ne = math.hypot(e[0], e[1])
        na = math.hypot(self.a[0], self.a[1])
        jdt = self.lim.jerk * dt
        if ne <= 1.5 * jdt * dt and na <= jdt:
            # at the target within one period's jerk: snap (no chatter around it)
            self.v = list(self.cmd)
            self.a = [0.0, 0.0]
            a_next = [0.0, 0.0]
            if self.state == BRAKING:
                self.state = HOLDING
        else:
            mag = min(self.lim.acc, math.sqrt(self.lim.jerk * ne)) / ne if ne > 0 else 0.0
            da = [e[0] * mag - self.a[0], e[1] * mag - self.a[1]]
            nda = math.hypot(da[0], da[1])
            if nda > jdt:
                da = [da[0] * jdt / nda, da[1] * jdt / nda]
            a_next = [self.a[0] + da[0], self.a[1] + da[1]]
        self._write(float(t), a_next)

    def _start_plan(self, t: float) -> None:
        gx, gy, cruise = self.goal
        if math.hypot(gx - self.p[0], gy - self.p[1]) <= 1e-6:      # there already
            self._arrive()
            return
        self._plan = plan_waypoints([(self.p[0], self.p[1]), (gx, gy)], cruise, 0.0, self.lim,
                                    where="target point")
        self._plan_t0 = t

    def _arrive(self) -> None:
        gx, gy, _ = self.goal
        self.p, self.v, self.a, self.cmd = [gx, gy], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]
        self.goal, self._plan = None, None
        self.state = HOLDING

    def _follow_plan(self, t: float) -> None:
        tab = self._plan
        tau = t - self._plan_t0
        if tau >= tab[-1, 0]:                     # the last row: at rest on the point
            self._arrive()
            self._write(t, [0.0, 0.0])
            return
        row = self.table[0]
        row[0], row[1] = t, self.dt
        for k in range(2):
            c = _shifted(tab, tau, k)
            row[2 + 5 * k:7 + 5 * k] = c
            self.p[k], self.v[k], self.a[k] = c[0], c[1], 2.0 * c[2]
        # what the velocity mode integrates from, should a setpoint take over next period
        self._a_next = [2.0 * _shifted(tab, tau + self.dt, k)[2] for k in range(2)]

    def _write(self, t: float, a_next: list[float]) -> None:
        self._a_next = a_next
        row = self.table[0]
        row[0], row[1] = t, self.dt
        for k in range(2):
            J = (a_next[k] - self.a[k]) / self.dt
            row[2 + 5 * k:7 + 5 * k] = (self.p[k], self.v[k], 0.5 * self.a[k], J / 6.0, 0.0)


def _shifted(tab: np.ndarray, tau: float, k: int) -> tuple[float, ...]:
    """Coefficients of axis ``k`` of the piece of ``tab`` at ``tau``, re-expanded about
    ``tau`` (a quartic shifted by ``s``: ``c_j' = sum_m C(m, j) c_m s^(m - j)``)."""
    i = 0
    while i + 1 < tab.shape[0] and tab[i + 1, 0] <= tau:
        i += 1
    s = max(tau - tab[i, 0], 0.0)
    c0, c1, c2, c3, c4 = (float(v) for v in tab[i, 2 + 5 * k:7 + 5 * k])
    return ((((c4 * s + c3) * s + c2) * s + c1) * s + c0,
            ((4.0 * c4 * s + 3.0 * c3) * s + 2.0 * c2) * s + c1,
            (6.0 * c4 * s + 3.0 * c3) * s + c2,
            4.0 * c4 * s + c3,
            c4)
