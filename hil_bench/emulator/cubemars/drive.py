"""One emulated CubeMars AK drive in MIT mode: motor mode, error code, CAN timeout,
set-zero, torque path (pure).

Modes: out of motor mode at power-up; the enter-motor-mode frame enters it (refused while
an error is reported), the exit frame leaves it; in motor mode each command's values
replace the last ones (out of it they are ignored); with a CAN timeout, no frame for
``can_timeout_s`` in motor mode leaves it (``tripped_at``). An error leaves motor mode.

Torque path (output shaft): in motor mode ``Kp (p - p_meas) + Kd (v - v_meas) + t_ff``
(the MIT law; this project's commands have Kp = Kd = 0) clamped to the drive's limit,
through a first-order current loop (``current_lag_s``, exact step); none out of it. The
joint sees ``direction * gear_ratio * t`` (``gear_ratio`` of a reduction after the
actuator). The interface toward the plant integration (``step``, ``watchdog_deadline``,
``applied``, ``state``) is the native drive model's (:mod:`hil_bench.emulator.motors`).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import can_protocol.cubemars as cm
from firmware_py.config.drives import JointDrive
from hil_bench.emulator.cubemars.config import CubeMarsEmulatorConfig

__all__ = ["CubeMarsDrive"]


class CubeMarsDrive:
    """One drive with its motor, encoder and gearbox (``joint`` as wired); ``shaft``
    returns the output shaft's position from the encoder's own zero [rad, unwrapped] and
    velocity [rad/s] now; the drive reports the position less ``zero_shift`` (what a
    set-zero frame made zero)."""

    def __init__(self, cfg: CubeMarsEmulatorConfig, joint: JointDrive, ranges: cm.Ranges,
                 shaft: Callable[[], tuple[float, float]] = lambda: (0.0, 0.0)) -> None:
        self.cfg = cfg
        self.joint = joint
        self.ranges = ranges
        self.shaft = shaft
        self.limit = min(cfg.torque_limit_nm or ranges.t_max, ranges.t_max)
        self.motor_mode = False
        self.error = 0
        self.command = cm.Command(0.0, 0.0, 0.0, 0.0, 0.0)
        self.torque = 0.0               # output-shaft torque now [N m]
        self.zero_shift = 0.0           # output-shaft position made zero by set-zero [rad]
        self.silent_until = -math.inf
        self._last_frame = -math.inf
        self.entered_at: float | None = None
        self.exited_at: float | None = None
        self.tripped_at: float | None = None
        self.commands = 0

    # -- view for the plant integration -------------------------------------------------
    @property
    def state(self) -> str:
        return "closed_loop" if self.motor_mode else "idle"

    @property
    def watchdog_deadline(self) -> float:
        timeout = self.cfg.can_timeout_s
        return self._last_frame + timeout if self.motor_mode and timeout > 0.0 else math.inf

    @property
    def last_command(self) -> float:
        return self._last_frame

    @property
    def pure_torque(self) -> bool:
        """Kp = Kd = 0: the torque is the feed-forward alone."""
        return self.command.kp == 0.0 and self.command.kd == 0.0

    def applied(self) -> float:
        """Joint torque now [N m]."""
        return self.joint.direction * self.joint.gear_ratio * self.torque

    def target(self) -> float:
        """The MIT law's torque now, clamped to the drive's limit [N m, output shaft]."""
        c = self.command
        t = c.torque
        if c.kp != 0.0 or c.kd != 0.0:
            p, v = self.shaft()
            t += c.kp * (c.position - (p - self.zero_shift)) + c.kd * (c.velocity - v)
        lim = self.limit
        return lim if t > lim else -lim if t < -lim else t

    def step(self, now: float, dt: float) -> float:
        """Advance over ``[now - dt, now]``; return the joint torque [N m]."""
        if self.motor_mode and now >= self.watchdog_deadline - 1e-12:
            self._leave(now)
            self.tripped_at = now
        if not self.motor_mode:
            self.torque = 0.0
            return 0.0
        target = self.target()
        lag = self.cfg.current_lag_s
        if lag > 0.0 and dt > 0.0:
            self.torque += (1.0 - math.exp(-dt / lag)) * (target - self.torque)
        elif lag == 0.0:
            self.torque = target
        return self.applied()

    # -- frames -------------------------------------------------------------------------
    def take(self, data: bytes, now: float) -> None:
        """A frame of 8 bytes to this drive: a special frame or a command."""
        self._last_frame = now
        if data == cm.ENTER_MOTOR_MODE:
            if not self.error and not self.motor_mode:
                self.motor_mode = True
                self.entered_at = now
                self.torque = 0.0
                self.command = cm.Command(0.0, 0.0, 0.0, 0.0, 0.0)
        elif data == cm.EXIT_MOTOR_MODE:
            self._leave(now)
        elif data == cm.SET_ZERO:
            self.zero_shift = self.shaft()[0]
            self.silent_until = now + self.cfg.zero_silence_s
        elif self.motor_mode:
            self.command = cm.unpack_command(data, self.ranges)
            self.commands += 1

    def _leave(self, now: float) -> None:
        if self.motor_mode:
            self.exited_at = now
        self.motor_mode = False
        self.torque = 0.0

    def set_error(self, code: int, now: float) -> None:
        """An error reported from now on (0: none); any error leaves motor mode."""
        self.error = code
        if code:
            self._leave(now)
