"""The emulated drives of the ODrive family: two ODrive axes on CANSimple.

The emulator core (:class:`hil_bench.emulator.core.EmulatorCore`) holds them instead of
sphere-contract drives; plant, IMU, lock-step and operator are the same. On the bus they
answer as the ODrive does (docs/drives.md, DRIVES.md §3): ids ``node << 5 | cmd``, the DBC's
layouts, short frames read with missing bytes as 0, an RTR frame or a data frame of DLC 0
on a ``Get_*`` id answered with that message (Get_Version only on 0.6), heartbeat and
encoder estimates every ``heartbeat_msg_rate_ms`` / ``encoder_msg_rate_ms``, the axis
state machine, watchdog, Estop and Clear_Errors of :mod:`hil_bench.emulator.odrive.axis`.
Encoder estimates are motor side: ``pos = direction * gear * q / 2 pi + zero_offset``,
quantised to ``1 / cpr`` turn, ``vel = direction * gear * dq / 2 pi`` plus noise. The
sphere contract's motor frames are not the ODrive's language and are ignored.

Injected drive faults (``[odrive_emulator] faults``) start at plant time ``start_s``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import can
import numpy as np

import can_protocol as cp
import can_protocol.odrive as od
from hil_bench.emulator.drive_faults import DriveFault
from hil_bench.emulator.drives import EmulatedDrives, EmulatorHost, FineRows
from hil_bench.emulator.odrive.axis import ERROR_BITS, ODriveAxis
from hil_bench.emulator.odrive.config import ODriveEmulatorConfig, ODriveFault

__all__ = ["ODriveEmulatedDrives", "odrive_receive_filters"]

_GET = {"0.6": (od.Cmd.GET_VERSION, od.Cmd.HEARTBEAT, od.Cmd.GET_ERROR,
                od.Cmd.GET_ENCODER_ESTIMATES, od.Cmd.GET_IQ, od.Cmd.GET_TEMPERATURE,
                od.Cmd.GET_BUS_VOLTAGE_CURRENT, od.Cmd.GET_TORQUES),
        "0.5": (od.Cmd.HEARTBEAT, 0x03, 0x04, od.Cmd.GET_ENCODER_ESTIMATES, od.Cmd.GET_IQ,
                od.Cmd.GET_BUS_VOLTAGE_CURRENT)}
_FEEDS_06 = (od.Cmd.SET_INPUT_POS, od.Cmd.SET_INPUT_VEL, od.Cmd.SET_INPUT_TORQUE)
_LATCHED = ("drv_fault", "undervoltage", "motor_over_temp")
_TWO_PI = 2.0 * math.pi
_CLOSED_LOOP = od.AxisState.CLOSED_LOOP_CONTROL
_TORQUE_CONTROL = od.ControlMode.TORQUE_CONTROL


def odrive_receive_filters(scenario: Any) -> list[dict[str, int]]:
    """Kernel filters for the ODrive bench: every id of its nodes, and the controller's
    status, step-done and E-stop frames of the contract."""
    bus = getattr(scenario, "bus", None) or cp.BusConfig()
    F = cp.Function
    ids = {cp.frame_id(bus, f, bus.controller)
           for f in (F.CONTROLLER_STATUS, F.STEP_DONE, F.ESTOP)}
    for j in scenario.drives.joints:
        ids.update(od.node_ids(j.node))
    return [{"can_id": i, "can_mask": 0x7FF, "extended": False} for i in sorted(ids)]


class ODriveEmulatedDrives(EmulatedDrives):
    """Two ODrive axes (``[drives]`` as wired, ``[odrive_emulator]`` as configured on the
    drives)."""

    fault_type = ODriveFault
    label = "ODrive node"
    table = "odrive_emulator"
    config_type = ODriveEmulatorConfig

    def __init__(self, scenario: Any, host: EmulatorHost, **_: Any) -> None:
        super().__init__(scenario, host)
        drives = self.two_joints(scenario, "odrive")
        cfg = self.ocfg = self.own_config()
        self.fw = cfg.firmware
        self.codecs = od.CODECS[self.fw]
        self.axes = [ODriveAxis(cfg, j) for j in drives.joints]
        self.models = self.axes
        self.nodes = tuple(j.node for j in drives.joints)
        self.by_node = dict(zip(self.nodes, self.axes, strict=True))
        self._ids = frozenset(i for n in self.nodes for i in od.node_ids(n))
        self.held = cfg.current_lag_s == 0.0
        self._factor = [j.direction * j.gear_ratio for j in drives.joints]
        self.encoder_period = (cfg.encoder_msg_rate_ms * 1e-3 if cfg.encoder_msg_rate_ms
                               else math.inf)
        self.status_period = cfg.heartbeat_msg_rate_ms * 1e-3 if cfg.heartbeat_msg_rate_ms \
            else 1e9
        self._rng = np.random.default_rng(cfg.seed)
        self._answers: list[tuple[int, int]] = []
        self.set_faults(cfg.faults, "odrive_emulator", "the drives' nodes")

    # -- frames in ----------------------------------------------------------------------
    def raw_handler(self) -> Callable[[can.Message, float], bool] | None:
        return self._handle

    def _handle(self, msg: can.Message, now: float) -> bool:
        if msg.arbitration_id in self._ids and not msg.is_extended_id:
            self._handle_odrive(msg, now)
            return True
        return False

    def _handle_odrive(self, msg: can.Message, now: float) -> None:
        node, cmd = od.split_id(msg.arbitration_id)
        ax = self.by_node[node]
        if self.host.silent(now):
            return
        if msg.is_remote_frame or (msg.dlc == 0 and cmd in _GET[self.fw]):
            if cmd in _GET[self.fw]:
                self._answers.append((node, cmd))
            return
        if cmd in _FEEDS_06 and self.fault_active("watchdog_starve", node):
            return                     # lost in the host's full transmit queue
        if self.fw == "0.5":
            ax.feed(now)               # 0.5: every frame addressed to the node feeds
        codec = self.codecs.get(cmd)
        if codec is None:
            return
        data = bytes(msg.data)
        if cmd == od.Cmd.SET_INPUT_TORQUE:
            ax.set_input_torque(codec.decode(data).input_torque, now)
            self.host.command_taken()
        elif cmd in (od.Cmd.SET_INPUT_POS, od.Cmd.SET_INPUT_VEL):
            ax.feed(now)
        elif cmd == od.Cmd.SET_AXIS_STATE:
            ax.set_axis_state(codec.decode(data).axis_requested_state, now)
            self.host.maybe_release(now)
        elif cmd == od.Cmd.SET_CONTROLLER_MODE:
            v = codec.decode(data)
            ax.set_controller_mode(v.control_mode, v.input_mode)
        elif cmd == od.Cmd.CLEAR_ERRORS:
            ax.clear_errors()
        elif cmd == od.Cmd.ESTOP:
            ax.estop(now)

    # -- plant integration --------------------------------------------------------------
    def fine_limits(self) -> tuple[Sequence[float] | float, Sequence[float] | float, float]:
        # an axis' torque is motor side, the joint's direction * gear ratio times it
        # (ODriveAxis.applied)
        return self.ocfg.torque_limit_nm, self._factor, self.ocfg.current_lag_s

    def fine_rows(self, t: float, t_end: float, rows: FineRows) -> bool:
        """The axes' rows for the compiled fine steps: none finishing a calibration within
        the span, each in closed loop with its watchdog not due within it
        (ODriveAxis.step's tests) or in another state (no torque)."""
        torque, target, armed = rows[0], rows[1], rows[2]
        for j, ax in enumerate(self.axes):
            if not t_end < ax.calibration_done_at:
                return False
            if ax.axis_state != _CLOSED_LOOP:
                armed[j] = 0.0
                continue
            if not t_end < ax.watchdog_deadline - 1e-12:
                return False
            torque[j] = ax.torque_motor
            target[j] = ax.input_torque if ax.control_mode == _TORQUE_CONTROL else 0.0
            armed[j] = 1.0
        return True

    def fine_done(self, reached: list[float]) -> None:
        for j, ax in enumerate(self.axes):
            if ax.axis_state == _CLOSED_LOOP:
                ax.torque_motor = reached[j]

    # -- faults -------------------------------------------------------------------------
    def start_fault(self, fault: DriveFault, now: float) -> None:
        if fault.kind in _LATCHED:
            self.by_node[fault.node].error(ERROR_BITS[self.fw][fault.kind], now)

    # -- frames out ---------------------------------------------------------------------
    def before_advance(self, now: float) -> list[can.Message]:
        self.inject(now)
        out = [self._answer(node, cmd, now) for node, cmd in self._answers]
        self._answers.clear()
        return out

    def _answer(self, node: int, cmd: int, t: float) -> can.Message:
        ax = self.by_node[node]
        c = self.codecs[cmd]
        if cmd == od.Cmd.GET_VERSION:
            hw, fw = self.ocfg.hw_version, self.ocfg.fw_version
            data = c.encode(2, *hw, *fw, 0)
        elif cmd == od.Cmd.HEARTBEAT:
            data = self._heartbeat_data(ax)
        elif cmd == od.Cmd.GET_ENCODER_ESTIMATES:
            data = c.encode(*self._estimates(ax))
        elif cmd == od.Cmd.GET_ERROR and self.fw == "0.6":
            data = c.encode(ax.active_errors, ax.disarm_reason)
        elif cmd == od.Cmd.GET_IQ:
            iq = ax.torque_motor / self.ocfg.torque_constant_nm_per_a
            data = c.encode(ax.input_torque / self.ocfg.torque_constant_nm_per_a, iq)
        elif cmd == od.Cmd.GET_BUS_VOLTAGE_CURRENT:
            data = c.encode(self.ocfg.bus_voltage_v, 0.0)
        elif cmd == od.Cmd.GET_TORQUES:
            data = c.encode(ax.input_torque, ax.torque_motor)
        elif cmd == od.Cmd.GET_TEMPERATURE:
            data = c.encode(35.0, 90.0 if ax.active_errors & 0x2000 else 40.0)
        else:
            data = c.encode(*([0] * len(c.fields)))
        return od.message(node, cmd, data, timestamp=t)

    def _heartbeat_data(self, ax: ODriveAxis) -> bytes:
        c = self.codecs[od.Cmd.HEARTBEAT]
        if self.fw == "0.6":
            return c.encode(ax.active_errors, ax.axis_state, ax.procedure_result, 0)
        motor_flag = 1 if ax.active_errors & 0x40 else 0
        return c.encode(ax.active_errors, ax.axis_state, motor_flag, 0, 0, 0)

    def _estimates(self, ax: ODriveAxis) -> tuple[float, float]:
        j = self.axes.index(ax)
        y = self.host.plant_y
        jd = ax.joint
        k = jd.direction * jd.gear_ratio / _TWO_PI
        cpr = self.ocfg.cpr
        pos = round((k * float(y[9 + j]) + jd.zero_offset_turns) * cpr) / cpr
        vel = k * float(y[11 + j])
        if self.ocfg.vel_noise_turns_s > 0.0:
            vel += self.ocfg.vel_noise_turns_s * float(self._rng.standard_normal())
        return pos, vel

    def encoder_frames(self, t: float, out: list[can.Message]) -> None:
        encode = self.codecs[od.Cmd.GET_ENCODER_ESTIMATES].encode
        for node, ax in zip(self.nodes, self.axes, strict=True):
            out.append(od.message(node, od.Cmd.GET_ENCODER_ESTIMATES,
                                  encode(*self._estimates(ax)), timestamp=t))

    def status_frames(self, t: float, out: list[can.Message]) -> None:
        for node, ax in zip(self.nodes, self.axes, strict=True):
            if self.fault_active("heartbeat_stop", node):
                continue
            out.append(od.message(node, od.Cmd.HEARTBEAT, self._heartbeat_data(ax),
                                  timestamp=t))
            if self.fault_active("duplicate_node", node):
                # a second device configured with the same node id, idle and healthy
                twin = self.codecs[od.Cmd.HEARTBEAT].encode(
                    *([0, od.AxisState.IDLE] + [0] * (len(self.codecs[1].fields) - 2)))
                out.append(od.message(node, od.Cmd.HEARTBEAT, twin, timestamp=t))

    @classmethod
    def receive_filters(cls, scenario: Any) -> list[dict[str, int]]:
        return odrive_receive_filters(scenario)
