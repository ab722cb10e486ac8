"""Motor-controller model: what an ODrive/moteus-class drive does with torque commands.

Per drive: a state (``idle`` disarmed, ``closed_loop`` armed, ``fault``, ``estop``), a
fault code, a transport delay and first-order lag from command to torque, an output
clamp, and a command watchdog: no valid torque command for ``watchdog_s`` while armed
-> zero torque, state ``fault`` with code ``watchdog``, latched until the next arm
command. E-stop zeroes torque at once and latches until released and re-armed.
Pure: time comes in as arguments.
"""

from __future__ import annotations

import math
from collections import deque

from hil_bench.emulator.config import MotorsConfig

__all__ = ["MotorDrive", "FAULT_CODES", "STATES"]

STATES: tuple[str, ...] = ("idle", "closed_loop", "fault", "estop")
#: Fault codes a drive reports in its status frame.
FAULT_CODES: dict[str, int] = {"none": 0, "watchdog": 1, "estop": 2, "overtorque": 3}


class MotorDrive:
    """One motor controller.

    Parameters
    ----------
    cfg : MotorsConfig
        Limits, lag, delay and watchdog.
    """

    def __init__(self, cfg: MotorsConfig) -> None:
        self.cfg = cfg
        self.state = "idle"
        self.fault = "none"
        self.torque = 0.0               # torque acting on the joint now [N m]
        self._target = 0.0              # delayed command reaching the current loop [N m]
        self._queue: deque[tuple[float, float]] = deque()   # (effective time, command)
        self._last_cmd = -math.inf
        self._armed_at = -math.inf
        self.commands = 0
        self.tripped_at: float | None = None   # when the watchdog last zeroed the torque [s]

    # -- commands from the bus ------------------------------------------------------
    def arm(self, now: float) -> None:
        """Enter closed-loop torque control (clears a watchdog fault, not an E-stop)."""
        if self.state == "estop":
            return
        self.state = "closed_loop"
        self.fault = "none"
        self._armed_at = now
        self._last_cmd = now

    def disarm(self) -> None:
        """Go idle: zero torque, no watchdog."""
        if self.state != "estop":
            self.state = "idle"
        self._zero()

    def estop(self) -> None:
        """Zero torque at once; latched until :meth:`release`."""
        self.state = "estop"
        self.fault = "estop"
        self._zero()

    def release(self) -> None:
        """Release an E-stop: the drive goes idle and needs an arm command."""
        if self.state == "estop":
            self.state = "idle"
            self.fault = "none"

    def command(self, tau: float, now: float) -> None:
        """A valid torque command [N m] received at ``now``; it feeds the watchdog."""
        self.commands += 1
        if self.state != "closed_loop":
            return
        self._last_cmd = now
        self._queue.append((now + self.cfg.delay_s, float(tau)))

    # -- physics ----------------------------------------------------------------------
    def step(self, now: float, dt: float) -> float:
        """Advance the drive over ``[now - dt, now]``; return the joint torque [N m].

        Checks the watchdog first, then moves the lagged torque toward the delayed
        command: exact first-order step ``tau += (1 - exp(-dt/lag)) (target - tau)``.
        """
        if self.state != "closed_loop":
            return 0.0
        # watchdog_deadline inlined (closed loop): this runs on every fine plant step
        if now >= self._last_cmd + self.cfg.watchdog_s - 1e-12:
            self.state = "fault"
            self.fault = "watchdog"
            self.tripped_at = now
            self._zero()
            return 0.0
        queue = self._queue
        while queue and queue[0][0] <= now + 1e-12:
            self._target = queue.popleft()[1]
        cfg = self.cfg
        lim = cfg.torque_limit_nm
        target = min(max(self._target, -lim), lim)
        lag = cfg.lag_s
        if lag > 0.0:
            self.torque += (1.0 - math.exp(-dt / lag)) * (target - self.torque)
        else:
            self.torque = target
        return self.torque

    @property
    def watchdog_deadline(self) -> float:
        """Time at which the watchdog zeroes the torque unless a command comes [s]."""
        if self.state != "closed_loop":
            return math.inf
        return self._last_cmd + self.cfg.watchdog_s

    @property
    def last_command(self) -> float:
        """Time of the last valid command while armed [s]."""
        return self._last_cmd

    def applied(self) -> float:
        """Torque currently acting [N m] (held over the next integration step)."""
        return self.torque if self.state == "closed_loop" else 0.0

    def quiet_through(self, t: float, t_end: float) -> bool:
        """In closed loop: whether neither the watchdog nor a delayed command not yet due at
        ``t`` acts before ``t_end`` (:meth:`step`'s tests, false for every step of the
        span)."""
        if not t_end < self._last_cmd + self.cfg.watchdog_s - 1e-12:
            return False
        for effective, _ in self._queue:
            if effective > t:
                return effective > t_end + 1e-12
        return True

    def take_due(self, t: float) -> float:
        """Take the commands due by ``t`` into the current loop's target, as the first
        step after ``t`` does; the target [N m]."""
        queue = self._queue
        while queue and queue[0][0] <= t:
            self._target = queue.popleft()[1]
        return self._target

    def _zero(self) -> None:
        self.torque = 0.0
        self._target = 0.0
        self._queue.clear()

