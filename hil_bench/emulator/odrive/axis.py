"""One emulated ODrive axis: state machine, errors, watchdog, torque path (pure).

States follow the ODrive's AxisState: IDLE, the calibration states (a request reports
procedure result BUSY, then SUCCESS and IDLE after ``calibration_s``), CLOSED_LOOP_CONTROL
(refused with NOT_CALIBRATED while not calibrated, and while an error is active). Any
error disarms to IDLE and stays active (in the heartbeat) and latched (disarm reason)
until Clear_Errors, which does not change the state. Estop sets ESTOP_REQUESTED. The
watchdog, armed in closed loop, expires ``watchdog_timeout_s`` after the last feed
(0.6: Set_Input_* and entering closed loop; 0.5: every frame addressed to the node)
with WATCHDOG_TIMER_EXPIRED.

Torque path: the input torque (motor side) is applied only in closed loop with control
mode TORQUE_CONTROL, clamped to the drive's limit, through a first-order current loop
(``current_lag_s``, exact step), and reaches the joint through the gearbox:
``tau_joint = direction * gear_ratio * tau_motor``. The interface toward the plant
integration (``step``, ``watchdog_deadline``, ``applied``, ``state``) is the native
drive model's (:mod:`hil_bench.emulator.motors`).
"""

from __future__ import annotations

import math

import can_protocol.odrive as od
from firmware_py.config.drives import JointDrive
from hil_bench.emulator.odrive.config import ODriveEmulatorConfig

__all__ = ["ODriveAxis"]

_CALIBRATION_STATES = (od.AxisState.FULL_CALIBRATION_SEQUENCE, od.AxisState.MOTOR_CALIBRATION,
                       od.AxisState.ENCODER_OFFSET_CALIBRATION)
#: error bits per firmware line for the injected conditions (0.5: axis-level summaries)
ERROR_BITS = {
    "0.6": {"drv_fault": 0x20, "undervoltage": 0x200, "motor_over_temp": 0x2000},
    "0.5": {"drv_fault": 0x40, "undervoltage": 0x40, "motor_over_temp": 0x40000},
}


class ODriveAxis:
    """One axis with its motor, encoder and gearbox (``joint``: node, gear, direction,
    zero offset as wired)."""

    def __init__(self, cfg: ODriveEmulatorConfig, joint: JointDrive) -> None:
        self.cfg = cfg
        self.joint = joint
        self.fw = cfg.firmware
        self.axis_state = od.AxisState.IDLE
        self.procedure_result = od.ProcedureResult.SUCCESS
        self.active_errors = 0
        self.disarm_reason = 0
        self.calibrated = cfg.calibrated
        self.control_mode = od.ControlMode.POSITION_CONTROL    # the ODrive's default
        self.input_mode = od.InputMode.PASSTHROUGH
        self.input_torque = 0.0
        self.torque_motor = 0.0          # current-loop output, motor side [N m]
        self._last_feed = -math.inf
        self._cal_done_at = math.inf
        self.tripped_at: float | None = None
        self.closed_at: float | None = None
        self.idle_at: float | None = None
        self.feeds = 0

    # -- view for the plant integration -------------------------------------------------
    @property
    def state(self) -> str:
        return "closed_loop" if self.axis_state == od.AxisState.CLOSED_LOOP_CONTROL else "idle"

    @property
    def watchdog_deadline(self) -> float:
        if self.axis_state != od.AxisState.CLOSED_LOOP_CONTROL or not self.cfg.enable_watchdog:
            return math.inf
        return self._last_feed + self.cfg.watchdog_timeout_s

    @property
    def last_command(self) -> float:
        return self._last_feed

    @property
    def calibration_done_at(self) -> float:
        """When the running calibration sequence ends [s] (inf: none running)."""
        return self._cal_done_at

    def applied(self) -> float:
        """Joint torque now [N m]."""
        if self.axis_state != od.AxisState.CLOSED_LOOP_CONTROL:
            return 0.0
        return self.joint.direction * self.joint.gear_ratio * self.torque_motor

    def step(self, now: float, dt: float) -> float:
        """Advance over ``[now - dt, now]``; return the joint torque [N m]."""
        if self._cal_done_at <= now:
            self._cal_done_at = math.inf
            self.calibrated = True
            self.procedure_result = od.ProcedureResult.SUCCESS
            self.axis_state = od.AxisState.IDLE
        if self.axis_state != od.AxisState.CLOSED_LOOP_CONTROL:
            return 0.0
        deadline = self._last_feed + self.cfg.watchdog_timeout_s
        if self.cfg.enable_watchdog and now >= deadline - 1e-12:
            self.tripped_at = now
            self.error(od.WATCHDOG_BIT[self.fw], now)
            return 0.0
        lim = self.cfg.torque_limit_nm
        target = self.input_torque if self.control_mode == od.ControlMode.TORQUE_CONTROL else 0.0
        target = min(max(target, -lim), lim)
        lag = self.cfg.current_lag_s
        if lag > 0.0:
            self.torque_motor += (1.0 - math.exp(-dt / lag)) * (target - self.torque_motor)
        else:
            self.torque_motor = target
        return self.applied()

    # -- conditions ---------------------------------------------------------------------
    def error(self, bits: int, now: float) -> None:
        """An error: active and latched, the axis disarms to IDLE."""
        self.active_errors |= bits
        self.disarm_reason |= bits
        self._disarm(now)

    def _disarm(self, now: float) -> None:
        if self.axis_state != od.AxisState.IDLE:
            self.idle_at = now
        self.axis_state = od.AxisState.IDLE
        self.torque_motor = 0.0

    # -- commands -----------------------------------------------------------------------
    def set_axis_state(self, requested: int, now: float) -> None:
        if requested == od.AxisState.IDLE:
            self._disarm(now)
            self.procedure_result = od.ProcedureResult.SUCCESS
        elif requested == od.AxisState.CLOSED_LOOP_CONTROL:
            if self.active_errors:
                self.procedure_result = od.ProcedureResult.DISARMED
            elif not self.calibrated:
                self.procedure_result = od.ProcedureResult.NOT_CALIBRATED
            else:
                if self.axis_state != od.AxisState.CLOSED_LOOP_CONTROL:
                    self.closed_at = now
                    self.torque_motor = 0.0
                self.axis_state = od.AxisState.CLOSED_LOOP_CONTROL
                self.procedure_result = od.ProcedureResult.SUCCESS
                self.feed(now)
        elif requested in _CALIBRATION_STATES:
            if self.axis_state == od.AxisState.IDLE and not self.active_errors:
                self.axis_state = od.AxisState(requested)
                self.procedure_result = od.ProcedureResult.BUSY
                self._cal_done_at = now + self.cfg.calibration_s
            else:
                self.procedure_result = od.ProcedureResult.INVALID_STATE
        else:
            self.procedure_result = od.ProcedureResult.INVALID_STATE

    def set_controller_mode(self, control_mode: int, input_mode: int) -> None:
        self.control_mode = control_mode
        self.input_mode = input_mode

    def set_input_torque(self, torque: float, now: float) -> None:
        self.input_torque = torque if math.isfinite(torque) else 0.0
        self.feed(now)

    def feed(self, now: float) -> None:
        self._last_feed = now
        self.feeds += 1

    def clear_errors(self) -> None:
        self.active_errors = 0
        self.disarm_reason = 0

    def estop(self, now: float) -> None:
        self.error(od.ESTOP_BIT[self.fw], now)
