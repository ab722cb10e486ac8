"""The plant and the drives' torques on it: the emulator's time integration.

:class:`PlantIntegrator` integrates the independently derived ball plant
(``hil_bench.plant.ball``, with the scenario's TRUE parameters, disturbance and rolling
resistance) in RK4 steps of ``1 / [sim] plant_hz`` on the grid ``k h`` (the steps the
offline simulation takes) with the torques the drive models deliver (lag, delay, clamp,
watchdog). A watchdog deadline splits a step, so the torque stops exactly on time.
Spans where nothing but the drives' lag acts go to the compiled fine steps
(:func:`hil_bench.emulator.fine_steps.fine_steps`) with rows the drives fill
(:meth:`hil_bench.emulator.drives.EmulatedDrives.fine_rows`); drives without lag or
delay take one RK4 call per span between commands.

The robot is held at its initial state until it is released (:attr:`t_release`); plant
time starts at that instant.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hil_bench.emulator.drives import EmulatedDrives
from hil_bench.emulator.fine_steps import fine_steps
from hil_bench.plant.ball import BallPlant

__all__ = ["PlantIntegrator", "EPS"]

#: Times closer than this are the same instant [s].
EPS = 1e-9


class PlantIntegrator:
    """The plant of ``scenario`` from ``y0``, driven by ``drives``' models.

    The plant's and the fine steps' kernels are compiled here, on a scratch plant: the
    first call would otherwise stall the real-time loop at the release for the length of
    a JIT compilation.
    """

    def __init__(self, scenario: Any, y0: np.ndarray, drives: EmulatedDrives) -> None:
        params = scenario.plant.params
        self.plant = BallPlant(params, scenario.plant.effects, y0=y0)
        self.scratch = BallPlant(params, scenario.plant.effects, y0=self.plant.y.copy())
        self.scratch.advance(1e-4, np.zeros(2), dt=1e-4)
        self.scratch.accel(np.zeros(2))
        self.h = 1.0 / scenario.sim.plant_hz
        self.drives = drives
        self.models = list(drives.models)
        self.held = drives.held
        self.t = 0.0
        self.t_release: float | None = None
        self.tau = np.zeros(len(self.models))
        # the drives' state for the compiled fine steps (hil_bench.emulator.fine_steps)
        # rows: torque, command, in closed loop (1.0), clamp, factor to the joint torque
        self._fs_drv = np.zeros((5, len(self.models)))
        clamp, factor, lag = drives.fine_limits()
        self._fs_drv[3] = clamp
        self._fs_drv[4] = factor
        rows = tuple(self._fs_drv)          # the rows as 1-d views
        self._fs_rows = (rows[0], rows[1], rows[2], rows[3])
        self._fs_par = np.array([self.h, lag])
        scratch = self.scratch
        fine_steps(scratch.y, 0.0, 1e-4, True, 0.0, 0.0, self._fs_drv.copy(), self._fs_par,
                   np.zeros(len(self.models)), scratch.pv, scratch.ext, scratch.dist)

    def integrate(self, t_end: float) -> None:
        """Plant and drives from :attr:`t` to ``t_end`` [s]."""
        if self.held:
            self._integrate_held(t_end)
            return
        drives = self.models
        h = self.h
        tau = self.tau
        t = self.t
        t_stop = t_end - EPS
        if t >= t_stop:
            self.t = max(t, t_end)
            return
        if self.fine_steps(t, t_end):
            return
        # bound once per call (frames are handled between calls, never inside the loop)
        indexed = tuple(enumerate(drives))
        t_release = self.t_release
        advance = self.plant.advance if t_release is not None else None
        floor = math.floor
        while t < t_stop:
            k = floor(t / h + EPS) + 1
            t_grid = k * h
            t_lim = t_grid if t_grid < t_end else t_end
            t1 = t_lim
            for d in drives:
                deadline = d.watchdog_deadline
                if deadline < t1:
                    t1 = deadline
            if t1 <= t:
                t1 = t_lim
            dt = t1 - t
            for j, drive in indexed:
                tau[j] = drive.step(t1, dt)
            if advance is not None:
                advance(t1 - t_release, tau, dt=dt)
            t = t1
        self.t = max(t, t_end)

    def fine_steps(self, t: float, t_end: float) -> bool:
        """The span ``[t, t_end]`` in one compiled call when nothing but the drives' lag
        acts inside it (no watchdog deadline, no delayed command, drives whose model the
        kernel has, a rolling plant); False (nothing done) otherwise, for the general
        loop."""
        plant = self.plant
        if plant.slips or not self.drives.fine_rows(t, t_end, self._fs_rows):
            return False
        t_release = self.t_release
        released = t_release is not None
        plant_t, t = fine_steps(plant.y, t, t_end, released, t_release if released else 0.0,
                                plant.t, self._fs_drv, self._fs_par, self.tau, plant.pv,
                                plant.ext, plant.dist)
        if released:
            plant.t = plant_t
        self.drives.fine_done(self._fs_drv[0].tolist())
        self.t = max(t, t_end)
        return True

    def _integrate_held(self, t_end: float) -> None:
        # drives without lag or delay hold their torque between commands and watchdog
        # deadlines: one RK4 call per span, on the same h-grid as the general path
        while self.t < t_end - EPS:
            t1 = min(t_end, *(d.watchdog_deadline for d in self.models))
            if t1 <= self.t:
                t1 = t_end
            for j, drive in enumerate(self.models):
                self.tau[j] = drive.step(self.t, 0.0)
            if self.t_release is not None:
                self.plant.advance(t1 - self.t_release, self.tau, dt=self.h)
            self.t = t1
            for drive in self.models:
                drive.step(t1, 0.0)
        self.t = max(self.t, t_end)
