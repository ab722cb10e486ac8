"""ODrive CANSimple drive family (firmware 0.6.x: ODrive S1 / Pro; 0.5.x: ODrive v3.x).

Units (docs/drives.md): the law's joint torque ``tau_j`` [N m] becomes the motor-side
``Set_Input_Torque = direction * tau_j / gear_ratio`` (clamped to the joint's motor-side
``torque_limit_nm``); ``Get_Encoder_Estimates`` (motor side, turns and turns/s) becomes
``q = direction * (pos - zero_offset_turns) * 2 pi / gear_ratio`` and
``dq = direction * vel * 2 pi / gear_ratio``.

Sequences: start -> Get_Version request to each drive (0.6: an answer of another line,
or none within ``version_timeout_s``, is refused; 0.5 has no Get_Version, so an answer
means a newer firmware and is refused, silence is accepted); arm -> Set_Controller_Mode
(TORQUE_CONTROL, PASSTHROUGH) while the axis is still idle, Clear_Errors,
Set_Axis_State(CLOSED_LOOP_CONTROL), confirmed by each heartbeat's state within
``arm_timeout_s``; disarm -> Set_Axis_State(IDLE); E-stop -> Estop to both drives.

Faults, named by the drive: an error bit in a heartbeat ``drive_fault:<node>:<NAME>``
(several joined by ``+``), an axis state other than CLOSED_LOOP_CONTROL once armed
``drive_state:<node>:<STATE>`` (with the procedure result when it says why),
``drive_stale:<node>:heartbeat`` / ``drive_stale:<node>:encoder``,
``drive_conflict:<node>:duplicate_node`` (a second device answering to the node id),
``drive_version:<node>:...``. On any fault: zero torque and Set_Axis_State(IDLE) to both
drives; torque again only after an explicit clear and arm (which clears the drives'
errors again).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any

import can

import can_protocol as cp
import can_protocol.odrive as od
from firmware_py.config.drives import JointDrive
from firmware_py.config.runtime import RuntimeConfig
from firmware_py.config.typed import ConfigError
from firmware_py.drives.base import CommandFrame, DriveFamily, DriveHost, check_two_joints
from firmware_py.drives.odrive.config import ODriveDrivesConfig

__all__ = ["ODriveDrives", "check_id_overlap"]

log = logging.getLogger(__name__)

_TWO_PI = 2.0 * math.pi
_ENGAGED_STATES = ("armed", "running")


@dataclass
class _Axis:
    joint: JointDrive
    j: int
    to_joint: float                 # rad of joint per motor turn, with the direction
    hb_seen: float = -math.inf
    hb_stamp: float = -math.inf     # the last heartbeat's bus timestamp
    enc_seen: float = -math.inf
    axis_state: int = od.AxisState.UNDEFINED
    axis_error: int = 0
    result: int = 0
    version: tuple[int, int, int] | None = None
    confirmed: bool = False


def check_id_overlap(drives: ODriveDrivesConfig, bus: cp.BusConfig) -> None:
    """ConfigError if a drive's 32 CANSimple ids hold an id the sphere contract uses for
    the controller, the IMU or the bench (the motor frames of the contract are unused)."""
    motors = set(bus.motors)
    motor_functions = {cp.Function.TORQUE_CMD, cp.Function.ENCODER, cp.Function.MOTOR_STATUS,
                       cp.Function.ARM_CMD}
    used = {fid: (f, n) for f, n, fid in cp.id_table(bus)
            if not (f in motor_functions and n in motors)}
    for joint in drives.joints:
        for fid in od.node_ids(joint.node):
            if fid in used:
                f, n = used[fid]
                raise ConfigError(
                    f"drives.joints: ODrive node {joint.node} uses ids 0x{joint.node << 5:03X}"
                    f"..0x{(joint.node << 5) + 31:03X}, which hold 0x{fid:03X} = {f.name} of "
                    f"node {n} of the sphere contract; pick another node id (odd ids below "
                    f"32 are free with the default [bus] node ids, docs/drives.md)")


class ODriveDrives(DriveFamily):
    """Two ODrive axes on CANSimple."""

    #: fresh once the start checks have passed: until then the controller is not ready
    streams = ("drives_started",)

    @classmethod
    def check_config(cls, drives: ODriveDrivesConfig, config: Any) -> None:
        check_two_joints(drives)
        check_id_overlap(drives, getattr(config, "bus", None) or cp.BusConfig())

    def __init__(self, drives: ODriveDrivesConfig, config: Any, host: DriveHost) -> None:
        super().__init__(drives, config, host)
        self.check_config(drives, config)
        rt = getattr(config, "runtime", None) or RuntimeConfig()
        self.fw = drives.firmware
        self.codecs = od.CODECS[self.fw]
        self.axes = [_Axis(jd, j, jd.direction * _TWO_PI / jd.gear_ratio)
                     for j, jd in enumerate(drives.joints)]
        self.by_node = {ax.joint.node: ax for ax in self.axes}
        self.raw_ids = frozenset(i for ax in self.axes for i in od.node_ids(ax.joint.node))
        self.hb_limit = drives.heartbeat_limit_s
        self.enc_limit = drives.encoder_timeout_periods * rt.period_s * (1.0 + 1e-9)
        self.duplicate_gap = 0.5 * drives.heartbeat_period_s
        self._t_start: float | None = None
        self._version_ok = self.fw == "0.5"    # 0.5: accepted once the wait is over
        self._version_fault = False
        self._engaged = False
        self._arm_t: float | None = None
        self._enc = self.codecs[od.Cmd.GET_ENCODER_ESTIMATES].decode
        self._hb = self.codecs[od.Cmd.HEARTBEAT].decode
        self._torque = self.codecs[od.Cmd.SET_INPUT_TORQUE].encode
        self._state = self.codecs[od.Cmd.SET_AXIS_STATE].encode
        self._mode = self.codecs[od.Cmd.SET_CONTROLLER_MODE].encode

    # -- frames in ----------------------------------------------------------------------
    def handle_raw(self, msg: can.Message, now: float) -> None:
        if msg.is_remote_frame:
            return                      # a request (from another host), not an answer
        node, cmd = od.split_id(msg.arbitration_id)
        ax = self.by_node[node]
        data = msg.data
        if cmd == od.Cmd.GET_ENCODER_ESTIMATES:
            if len(data) != 8:
                return
            pos, vel = self._enc(data)
            if not (math.isfinite(pos) and math.isfinite(vel)):
                self._fault(f"drive_value:{node}:encoder_nonfinite", node)
                return
            k = ax.to_joint
            self.host.joint_sample(ax.j, k * (pos - ax.joint.zero_offset_turns), k * vel, now)
            ax.enc_seen = now
        elif cmd == od.Cmd.HEARTBEAT:
            self._heartbeat(ax, self._hb(data), now, msg.timestamp or now)
        elif cmd == od.Cmd.GET_VERSION and self.fw == "0.6" and len(data) == 8:
            v = self.codecs[od.Cmd.GET_VERSION].decode(data)
            self._version(ax, (v.fw_version_major, v.fw_version_minor, v.fw_version_revision))
        elif cmd == od.Cmd.GET_VERSION and self.fw == "0.5" and len(data) == 8:
            # 0.5 firmware has no Get_Version: an answer is a newer firmware
            self._version(ax, (data[4], data[5], data[6]))

    def _heartbeat(self, ax: _Axis, hb: Any, now: float, stamp: float) -> None:
        node = ax.joint.node
        # two heartbeats of one node closer than half a period that disagree: a second
        # device with this node id (bus timestamps, so a late reader sees no duplicate)
        if stamp - ax.hb_stamp < self.duplicate_gap and (
                hb.axis_state != ax.axis_state or hb.axis_error != ax.axis_error):
            self._fault(f"drive_conflict:{node}:duplicate_node", node)
        ax.hb_seen = now
        ax.hb_stamp = stamp
        ax.axis_state = hb.axis_state
        ax.axis_error = hb.axis_error
        ax.result = getattr(hb, "procedure_result", 0)
        if self.host.state not in _ENGAGED_STATES:
            return
        if hb.axis_error:
            self._fault(f"drive_fault:{node}:{'+'.join(od.error_names(hb.axis_error, self.fw))}",
                        node)
        elif hb.axis_state == od.AxisState.CLOSED_LOOP_CONTROL:
            ax.confirmed = True
        elif ax.confirmed:
            self._fault(f"drive_state:{node}:{_state_name(hb.axis_state)}", node)

    def _version(self, ax: _Axis, fw: tuple[int, int, int]) -> None:
        ax.version = fw
        line = f"{fw[0]}.{fw[1]}"
        if line != self.fw:
            if not self._version_fault:
                log.error("ODrive node %d runs firmware %d.%d.%d, the configuration says the "
                          "%s line ([drives] firmware): refusing to arm", ax.joint.node, *fw,
                          self.fw)
            self._version_fault = True
            self._fault(f"drive_version:{ax.joint.node}:{line}.{fw[2]}_not_{self.fw}",
                        ax.joint.node)
        elif all(a.version is not None and f"{a.version[0]}.{a.version[1]}" == self.fw
                 for a in self.axes):
            self._version_ok = True

    def _fault(self, reason: str, node: int) -> None:
        self.host.drive_fault(reason, node)

    # -- arming -------------------------------------------------------------------------
    def _started(self, now: float) -> bool:
        if self._version_fault or self._t_start is None:
            return False
        if self.fw == "0.5":
            return now - self._t_start >= self.drives.version_timeout_s
        return self._version_ok

    def may_arm(self, now: float) -> bool:
        if self._started(now):
            return True
        log.warning("arm refused: the ODrive start checks have not passed (Get_Version, "
                    "[drives] firmware = %r)", self.fw)
        return False

    def command(self, command: cp.ArmCommand, now: float) -> list[can.Message]:
        frames: list[can.Message] = []
        if command == cp.ArmCommand.ARM:
            mode = self._mode(od.ControlMode.TORQUE_CONTROL, od.InputMode.PASSTHROUGH)
            clear = self.codecs[od.Cmd.CLEAR_ERRORS].encode(*(
                [0] * len(self.codecs[od.Cmd.CLEAR_ERRORS].fields)))
            closed = self._state(od.AxisState.CLOSED_LOOP_CONTROL)
            for ax in self.axes:
                n = ax.joint.node
                ax.confirmed = False
                frames += [od.message(n, od.Cmd.SET_CONTROLLER_MODE, mode, timestamp=now),
                           od.message(n, od.Cmd.CLEAR_ERRORS, clear, timestamp=now),
                           od.message(n, od.Cmd.SET_AXIS_STATE, closed, timestamp=now)]
            self._engaged = True
            self._arm_t = now
        elif command == cp.ArmCommand.DISARM:
            frames = self._idle(now)
        return frames

    def _idle(self, now: float) -> list[can.Message]:
        self._engaged = False
        self._arm_t = None
        idle = self._state(od.AxisState.IDLE)
        for ax in self.axes:
            ax.confirmed = False
        return [od.message(ax.joint.node, od.Cmd.SET_AXIS_STATE, idle, timestamp=now)
                for ax in self.axes]

    def estop_frames(self, now: float) -> list[can.Message]:
        self._engaged = False
        self._arm_t = None
        return [od.message(ax.joint.node, od.Cmd.ESTOP, b"", timestamp=now) for ax in self.axes]

    # -- supervision --------------------------------------------------------------------
    def check_streams(self, now: float, state: str) -> None:
        if self._started(now):
            self.host.stream_fresh("drives_started", now)
        if self._t_start is not None and not self._version_ok and not self._version_fault \
                and now - self._t_start > self.drives.version_timeout_s:
            missing = [ax.joint.node for ax in self.axes if ax.version is None]
            if missing:
                self._version_fault = True
                log.error("no Get_Version answer from ODrive node(s) %s within %.2f s: not "
                          "on the bus, or not a 0.6 firmware ([drives] firmware)", missing,
                          self.drives.version_timeout_s)
                self._fault(f"drive_version:{missing[0]}:no_answer", missing[0])
        if state not in _ENGAGED_STATES:
            return
        for ax in self.axes:
            if now - ax.hb_seen > self.hb_limit:
                self._fault(f"drive_stale:{ax.joint.node}:heartbeat", ax.joint.node)
                return
            if now - ax.enc_seen > self.enc_limit:
                self._fault(f"drive_stale:{ax.joint.node}:encoder", ax.joint.node)
                return

    def supervise(self, now: float, before: str, state: str) -> list[can.Message]:
        frames: list[can.Message] = []
        if self._t_start is None:
            self._t_start = now
            frames += [od.request(ax.joint.node, od.Cmd.GET_VERSION, timestamp=now)
                       for ax in self.axes]
        if self._arm_t is not None and state in _ENGAGED_STATES:
            if all(ax.confirmed for ax in self.axes):
                self._arm_t = None
            elif now - self._arm_t > self.drives.arm_timeout_s:
                ax = next(a for a in self.axes if not a.confirmed)
                why = _state_name(ax.axis_state)
                if ax.result not in (od.ProcedureResult.SUCCESS, od.ProcedureResult.BUSY):
                    why += f":{_result_name(ax.result)}"
                log.error("ODrive node %d not in CLOSED_LOOP_CONTROL %.3f s after the arm "
                          "request (state %s)", ax.joint.node, self.drives.arm_timeout_s, why)
                self._fault(f"drive_state:{ax.joint.node}:{why}", ax.joint.node)
        if self._engaged and self.host.state in ("fault", "estop"):
            frames += self._idle(now)
        return frames

    # -- torque -------------------------------------------------------------------------
    def torque_frames(self, tau: list[float], running: bool, now: float) -> list[can.Message]:
        out = []
        encode = self._torque
        for ax, value in zip(self.axes, tau, strict=True):
            jd = ax.joint
            m = jd.direction * value / jd.gear_ratio if running else 0.0
            lim = jd.torque_limit_nm
            m = lim if m > lim else -lim if m < -lim else (m if m == m else 0.0)
            out.append(od.message(jd.node, od.Cmd.SET_INPUT_TORQUE, encode(m), timestamp=now))
        return out

    def shutdown_frames(self, now: float) -> list[can.Message]:
        return self.torque_frames([0.0, 0.0], False, now) + self._idle(now)

    @classmethod
    def command_frames(cls, drives: ODriveDrivesConfig) -> tuple[CommandFrame, ...]:
        return tuple(CommandFrame(f"odrive_{j.node}.{_pascal(cmd.name)}",
                                  od.odrive_frame_id(j.node, cmd), False)
                     for cmd in od.HOST_COMMANDS for j in drives.joints)

    @classmethod
    def receive_ids(cls, drives: ODriveDrivesConfig, bus: cp.BusConfig) -> list[int]:
        cmds = (od.Cmd.GET_VERSION, od.Cmd.HEARTBEAT, od.Cmd.GET_ENCODER_ESTIMATES)
        return [od.odrive_frame_id(j.node, c) for j in drives.joints for c in cmds]


def _pascal(name: str) -> str:
    """``SET_INPUT_TORQUE`` -> ``Set_Input_Torque`` (the CANSimple message's name)."""
    return "_".join(w.capitalize() for w in name.split("_"))


def _state_name(state: int) -> str:
    try:
        return od.AxisState(state).name
    except ValueError:
        return f"STATE_{state}"


def _result_name(result: int) -> str:
    try:
        return od.ProcedureResult(result).name
    except ValueError:
        return f"RESULT_{result}"
