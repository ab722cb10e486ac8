"""moteus (mjbots) drive family: two servos on CAN FD, the register protocol.

Units (docs/drives.md): the law's joint torque ``tau_j`` [N m] becomes the motor-side
feed-forward torque ``direction * tau_j / gear_ratio`` (clamped to the joint's
``torque_limit_nm``, which is also written as the servo's maximum torque); the servo's
position [rev] and velocity [rev/s] (motor side, as the servo reports them when its
``motor_position.rotor_to_output_ratio`` is 1) become ``q = direction * (pos -
zero_offset_turns) * 2 pi / gear_ratio`` and ``dq = direction * vel * 2 pi / gear_ratio``.

Frames (``can_protocol.moteus``): every period one frame to each servo, id ``prefix << 16
| host << 8 | 0x8000 | servo`` (a reply is required). While the drives are engaged it is
a torque command (position mode 10 with kp_scale = kd_scale = 0, the feed-forward torque,
zero unless running, the maximum torque and the watchdog timeout register 0x027) with the
query; otherwise the query alone. Every query asks for mode, position, velocity, torque
and fault; the servo replies on ``prefix << 16 | servo << 8 | host``.

Sequences: arm -> stop (mode 0, which clears a fault or timeout) then position mode from
the same period, confirmed by the replies' mode 10 within ``arm_timeout_s`` (modes 2-4
are the servo preparing); disarm, E-stop, shutdown and any fault -> stop.

Faults, named by the drive: mode 1 ``drive_fault:<servo>:<FAULT_CODE_NAME>``, mode 11
``drive_fault:<servo>:TIMEOUT`` (the servo's watchdog), another mode once confirmed
``drive_state:<servo>:<MODE>``, no reply for ``encoder_timeout_periods`` periods
``drive_stale:<servo>:reply``, a non-finite value ``drive_value:<servo>:nonfinite``.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any

import can

import can_protocol as cp
import can_protocol.moteus as mo
from firmware_py.config.runtime import RuntimeConfig
from firmware_py.drives.base import CommandFrame, DriveFamily, DriveHost, check_two_joints
from firmware_py.drives.moteus.config import MoteusDrivesConfig, MoteusJoint

__all__ = ["MoteusDrives"]

log = logging.getLogger(__name__)

_TWO_PI = 2.0 * math.pi
_ENGAGED_STATES = ("armed", "running")
_POSITION, _FAULT, _TIMEOUT = mo.Mode.POSITION.value, mo.Mode.FAULT.value, mo.Mode.TIMEOUT.value
_PREPARING = (mo.Mode.STOPPED.value, mo.Mode.ENABLING.value, mo.Mode.CALIBRATING.value,
              mo.Mode.CALIBRATION_COMPLETE.value)


@dataclass
class _Servo:
    joint: MoteusJoint
    j: int
    to_joint: float                 # rad of joint per motor turn, with the direction
    command_id: int
    reply_id: int
    torque: mo.TorqueCommand
    seen: float = -math.inf
    mode: int = -1
    fault: int = 0
    confirmed: bool = False


class MoteusDrives(DriveFamily):
    """Two moteus servos on CAN FD."""

    raw_extended = True
    fd = True

    @classmethod
    def check_config(cls, drives: MoteusDrivesConfig, config: Any) -> None:
        check_two_joints(drives)

    def __init__(self, drives: MoteusDrivesConfig, config: Any, host: DriveHost) -> None:
        super().__init__(drives, config, host)
        self.check_config(drives, config)
        rt = getattr(config, "runtime", None) or RuntimeConfig()
        hid = drives.host_id
        self.servos = [
            _Servo(jd, j, jd.direction * _TWO_PI / jd.gear_ratio,
                   mo.arbitration_id(jd.node, hid, reply=True, prefix=jd.can_prefix),
                   mo.arbitration_id(hid, jd.node, prefix=jd.can_prefix),
                   mo.TorqueCommand(jd.torque_limit_nm, jd.watchdog_timeout_s))
            for j, jd in enumerate(drives.joints)]
        self.by_reply = {s.reply_id: s for s in self.servos}
        self.raw_ids = frozenset(self.by_reply)
        self.enc_limit = drives.encoder_timeout_periods * rt.period_s * (1.0 + 1e-9)
        self._engaged = False
        self._arm_t: float | None = None
        self._parse = mo.parse_state

    # -- frames in ----------------------------------------------------------------------
    def handle_raw(self, msg: can.Message, now: float) -> None:
        sv = self.by_reply[msg.arbitration_id]
        st = self._parse(msg.data)
        if st is None:
            return                      # not an answer to our query (another host's)
        node = sv.joint.node
        pos, vel = st.position, st.velocity
        if not (math.isfinite(pos) and math.isfinite(vel)):
            self.host.drive_fault(f"drive_value:{node}:nonfinite", node)
            return
        k = sv.to_joint
        self.host.joint_sample(sv.j, k * (pos - sv.joint.zero_offset_turns), k * vel, now)
        sv.seen = now
        mode = st.mode
        sv.mode, sv.fault = mode, st.fault
        if not self._engaged or self.host.state not in _ENGAGED_STATES:
            return
        if mode == _POSITION:
            sv.confirmed = True
        elif mode == _FAULT:
            self.host.drive_fault(f"drive_fault:{node}:{mo.fault_name(st.fault)}", node)
        elif mode == _TIMEOUT:
            self.host.drive_fault(f"drive_fault:{node}:TIMEOUT", node)
        elif sv.confirmed or mode not in _PREPARING:
            self.host.drive_fault(f"drive_state:{node}:{mo.mode_name(mode)}", node)

    # -- arming -------------------------------------------------------------------------
    def command(self, command: cp.ArmCommand, now: float) -> list[can.Message]:
        if command == cp.ArmCommand.ARM:
            # stop clears a latched fault or timeout; position mode follows this period
            frames = self._stop(now)
            for sv in self.servos:
                sv.confirmed = False
            self._engaged = True
            self._arm_t = now
            return frames
        if command == cp.ArmCommand.DISARM:
            return self._stop(now)
        return []

    def _stop(self, now: float) -> list[can.Message]:
        self._engaged = False
        self._arm_t = None
        for sv in self.servos:
            sv.confirmed = False
        return [mo.message(sv.command_id, mo.STOP, timestamp=now) for sv in self.servos]

    def estop_frames(self, now: float) -> list[can.Message]:
        return self._stop(now)

    # -- supervision --------------------------------------------------------------------
    def check_streams(self, now: float, state: str) -> None:
        if state not in _ENGAGED_STATES:
            return
        for sv in self.servos:
            if now - sv.seen > self.enc_limit:
                self.host.drive_fault(f"drive_stale:{sv.joint.node}:reply", sv.joint.node)
                return

    def supervise(self, now: float, before: str, state: str) -> list[can.Message]:
        if self._arm_t is not None and state in _ENGAGED_STATES:
            if all(sv.confirmed for sv in self.servos):
                self._arm_t = None
            elif now - self._arm_t > self.drives.arm_timeout_s:
                sv = next(s for s in self.servos if not s.confirmed)
                why = mo.mode_name(sv.mode) if sv.mode >= 0 else "NO_REPLY"
                log.error("moteus servo %d not in position mode %.3f s after the arm request "
                          "(mode %s)", sv.joint.node, self.drives.arm_timeout_s, why)
                self.host.drive_fault(f"drive_state:{sv.joint.node}:{why}", sv.joint.node)
        if self._engaged and self.host.state in ("fault", "estop"):
            return self._stop(now)
        return []

    # -- torque -------------------------------------------------------------------------
    def torque_frames(self, tau: list[float], running: bool, now: float) -> list[can.Message]:
        out = []
        message = mo.message
        if not self._engaged:
            query = mo.QUERY
            return [message(sv.command_id, query, timestamp=now) for sv in self.servos]
        for sv, value in zip(self.servos, tau, strict=True):
            jd = sv.joint
            m = jd.direction * value / jd.gear_ratio if running else 0.0
            lim = jd.torque_limit_nm
            m = lim if m > lim else -lim if m < -lim else (m if m == m else 0.0)
            out.append(message(sv.command_id, sv.torque.data(m), timestamp=now))
        return out

    def shutdown_frames(self, now: float) -> list[can.Message]:
        return self._stop(now)

    @classmethod
    def command_frames(cls, drives: MoteusDrivesConfig) -> tuple[CommandFrame, ...]:
        # every frame to a servo (query, torque, stop) is on its one command id
        return tuple(CommandFrame(f"moteus_{j.node}", mo.arbitration_id(
            j.node, drives.host_id, reply=True, prefix=j.can_prefix), True)
            for j in drives.joints)

    @classmethod
    def receive_ids(cls, drives: MoteusDrivesConfig, bus: cp.BusConfig) -> list[int]:
        return [mo.arbitration_id(drives.host_id, j.node, prefix=j.can_prefix)
                for j in drives.joints]
