"""One emulated moteus servo: modes, fault, watchdog, torque path (pure).

Modes (register 0x000): a position-mode command to a stopped servo passes the preparing
modes 2-4 for ``prepare_s`` and then is mode 10; a fault is mode 1 with its code in
register 0x00f; the watchdog (in mode 10, ``timeout`` [s] after the last position-mode
command, register 0x027 or ``servo.default_timeout_s``) latches mode 11. Modes 1 and 11
are left only by a stop (mode 0), which also clears the fault code; a position command
there changes nothing.

Torque path (motor side): in mode 10 the feed-forward torque (kp and kd scale are 0 in
this project's commands; a position or velocity term is not emulated) clamped to the
command's maximum torque and the servo's own limit, through a first-order current loop
(``current_lag_s``, exact step); in mode 11 with ``timeout_mode`` 12 a damping toward
zero velocity; none otherwise. The joint sees ``direction * gear_ratio * tau_motor``.
The interface toward the plant integration (``step``, ``watchdog_deadline``, ``applied``,
``state``) is the native drive model's (:mod:`hil_bench.emulator.motors`).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import can_protocol.moteus as mo
from firmware_py.config.drives import JointDrive
from hil_bench.emulator.moteus.config import MoteusEmulatorConfig

__all__ = ["MoteusServo"]

_M = mo.Mode
_R = mo.Register
_PREPARING = (_M.ENABLING, _M.CALIBRATING, _M.CALIBRATION_COMPLETE)


class MoteusServo:
    """One servo with its motor, encoder and gearbox (``joint`` as wired);
    ``velocity`` returns the motor's velocity [rev/s] now (for the timeout damping)."""

    def __init__(self, cfg: MoteusEmulatorConfig, joint: JointDrive,
                 velocity: Callable[[], float] = lambda: 0.0) -> None:
        self.cfg = cfg
        self.joint = joint
        self.velocity = velocity
        self.mode = int(_M.STOPPED)
        self.fault = 0
        self.ff_torque = 0.0
        self.max_torque = math.inf
        self.timeout = cfg.default_timeout_s
        self.registers: dict[int, float] = {}
        self.torque_motor = 0.0
        self._last_feed = -math.inf
        self._ready_at = math.inf
        self.tripped_at: float | None = None
        self.stopped_at: float | None = None
        self.position_at: float | None = None
        self.commands = 0

    # -- view for the plant integration -------------------------------------------------
    @property
    def state(self) -> str:
        return "closed_loop" if self.mode == _M.POSITION else "idle"

    @property
    def watchdog_deadline(self) -> float:
        return self._last_feed + self.timeout if self.mode == _M.POSITION else math.inf

    @property
    def last_command(self) -> float:
        return self._last_feed

    def applied(self) -> float:
        """Joint torque now [N m]."""
        return self.joint.direction * self.joint.gear_ratio * self.torque_motor

    def step(self, now: float, dt: float) -> float:
        """Advance over ``[now - dt, now]``; return the joint torque [N m]."""
        if self.mode in _PREPARING and now >= self._ready_at - 1e-12:
            self._enter_position(now)
        if self.mode == _M.POSITION and now >= self._last_feed + self.timeout - 1e-12:
            self.mode = int(_M.TIMEOUT)
            self.tripped_at = now
        if self.mode == _M.POSITION:
            lim = min(self.cfg.torque_limit_nm, self.max_torque)
            target = min(max(self.ff_torque, -lim), lim)
        elif self.mode == _M.TIMEOUT and self.cfg.timeout_mode == 12:
            lim = self.cfg.torque_limit_nm
            target = min(max(-self.cfg.timeout_kd_nm_s_per_rev * self.velocity(), -lim), lim)
        else:
            self.torque_motor = 0.0
            return 0.0
        lag = self.cfg.current_lag_s
        if lag > 0.0 and dt > 0.0:
            self.torque_motor += (1.0 - math.exp(-dt / lag)) * (target - self.torque_motor)
        elif lag == 0.0:
            self.torque_motor = target
        return self.applied()

    # -- commands -----------------------------------------------------------------------
    def write(self, register: int, value: float) -> None:
        """A command register (0x020..0x027) of the frame being taken."""
        self.registers[register] = value
        if register == mo.Register.COMMAND_FEEDFORWARD_TORQUE:
            self.ff_torque = value if math.isfinite(value) else 0.0
        elif register == mo.Register.COMMAND_POSITION_MAX_TORQUE:
            self.max_torque = abs(value) if math.isfinite(value) else math.inf
        elif register == mo.Register.COMMAND_TIMEOUT:
            self.timeout = value if math.isfinite(value) and value > 0 else math.inf

    def torque_command(self, torque: float, max_torque: float, timeout: float) -> None:
        """The registers of the controller's torque command, as :meth:`write` takes them
        one by one: feed-forward torque, kp and kd scale 0, maximum torque, timeout."""
        regs = self.registers
        regs[_R.COMMAND_FEEDFORWARD_TORQUE] = torque
        regs[_R.COMMAND_KP_SCALE] = 0.0
        regs[_R.COMMAND_KD_SCALE] = 0.0
        regs[_R.COMMAND_POSITION_MAX_TORQUE] = max_torque
        regs[_R.COMMAND_TIMEOUT] = timeout
        self.ff_torque = torque if math.isfinite(torque) else 0.0
        self.max_torque = abs(max_torque) if math.isfinite(max_torque) else math.inf
        self.timeout = timeout if math.isfinite(timeout) and timeout > 0 else math.inf

    def set_mode(self, mode: int, now: float) -> None:
        """The mode written by a frame (after the frame's other registers)."""
        if mode == _M.STOPPED:
            if self.mode != _M.STOPPED:
                self.stopped_at = now
            self.mode = int(_M.STOPPED)
            self.fault = 0
            self.torque_motor = 0.0
            self.timeout = self.cfg.default_timeout_s
            self.registers.clear()
            self.ff_torque, self.max_torque = 0.0, math.inf
        elif mode == _M.POSITION:
            if self.mode in (_M.FAULT, _M.TIMEOUT):
                return                      # latched: only a stop leaves
            self._last_feed = now
            self.commands += 1
            if self.mode == _M.STOPPED:
                self._ready_at = now + self.cfg.prepare_s
                self.mode = int(_M.ENABLING)
                if self.cfg.prepare_s == 0.0:
                    self._enter_position(now)
        # other modes (voltage, current, ...) are not this project's: ignored

    def _enter_position(self, now: float) -> None:
        self.mode = int(_M.POSITION)
        self.position_at = now
        self._ready_at = math.inf
        self.torque_motor = 0.0

    def set_fault(self, code: int, now: float) -> None:
        """A fault: mode 1 with ``code``, no torque."""
        if self.mode != _M.FAULT:
            self.stopped_at = now
        self.mode = int(_M.FAULT)
        self.fault = code
        self.torque_motor = 0.0
