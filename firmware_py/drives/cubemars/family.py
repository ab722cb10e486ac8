"""CubeMars AK drive family: two AK actuators in MIT mode on classic CAN.

Units (docs/drives.md): the law's joint torque ``tau_j`` [N m] becomes the feed-forward
torque at the actuator's output shaft ``t_ff = direction * tau_j / gear_ratio`` (the gear
ratio of a reduction after the actuator, 1 when the joint is on the output shaft; clamped
to the joint's ``torque_limit_nm`` and the model's range), with Kp = Kd = 0; the reply's
output-shaft position [rad], which wraps at the model's ``+-p_max``, is unwrapped by
counting wraps, and ``q = direction * (p - 2 pi zero_offset_turns) / gear_ratio``,
``dq = direction * v / gear_ratio``.

Frames (``can_protocol.cubemars``): every period one command to each drive on its CAN id
(zero torque unless running); the drive answers each frame it takes with one reply on the
master id (``[drives] host_id``), byte 0 its motor id: the replies are the feedback.

Sequences: arm -> enter motor mode, confirmed by a reply without an error code from each
drive within ``arm_timeout_s`` (the reply carries no mode: that it answers is what there
is to see); disarm, E-stop, shutdown and any fault -> zero torque and exit motor mode.

Faults, named by the drive: a reply's error code ``drive_fault:<node>:<ERROR_NAME>``, no
reply for ``encoder_timeout_periods`` periods while engaged ``drive_stale:<node>:reply``.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any

import can

import can_protocol as cp
import can_protocol.cubemars as cm
from firmware_py.config.drives import JointDrive
from firmware_py.config.runtime import RuntimeConfig
from firmware_py.config.typed import ConfigError
from firmware_py.drives.base import CommandFrame, DriveFamily, DriveHost, check_two_joints
from firmware_py.drives.cubemars.config import CubeMarsDrivesConfig

__all__ = ["CubeMarsDrives", "check_cubemars_ids"]

log = logging.getLogger(__name__)

_TWO_PI = 2.0 * math.pi
_ENGAGED_STATES = ("armed", "running")


@dataclass
class _Drive:
    joint: JointDrive
    j: int
    to_joint: float                 # joint rad per output-shaft rad, with the direction
    zero: float                     # output-shaft position at joint angle 0 [rad]
    unwrap: cm.Unwrap
    seen: float = -math.inf
    error: int = 0
    confirmed: bool = False


def check_cubemars_ids(drives: CubeMarsDrivesConfig, bus: cp.BusConfig) -> None:
    """ConfigError if a motor id or the master id is one the sphere contract uses for the
    controller, the IMU or the bench (the contract's motor frames are unused)."""
    nodes = [j.node for j in drives.joints]
    motors = set(bus.motors)
    motor_functions = {cp.Function.TORQUE_CMD, cp.Function.ENCODER, cp.Function.MOTOR_STATUS,
                       cp.Function.ARM_CMD}
    used = {fid: (f, n) for f, n, fid in cp.id_table(bus)
            if not (f in motor_functions and n in motors)}
    for fid in [*nodes, drives.host_id]:
        if fid in used:
            f, n = used[fid]
            raise ConfigError(f"drives: CubeMars id 0x{fid:03X} is {f.name} of node {n} of "
                              f"the sphere contract; pick another motor or master id "
                              f"(docs/drives.md)")


class CubeMarsDrives(DriveFamily):
    """Two CubeMars AK actuators in MIT mode."""

    native = False

    @classmethod
    def check_config(cls, drives: CubeMarsDrivesConfig, config: Any) -> None:
        check_two_joints(drives)
        check_cubemars_ids(drives, getattr(config, "bus", None) or cp.BusConfig())

    def __init__(self, drives: CubeMarsDrivesConfig, config: Any, host: DriveHost) -> None:
        super().__init__(drives, config, host)
        self.check_config(drives, config)
        rt = getattr(config, "runtime", None) or RuntimeConfig()
        self.ranges = cm.MODELS[drives.actuator]
        self.units = [_Drive(jd, j, jd.direction / jd.gear_ratio,
                             _TWO_PI * jd.zero_offset_turns, cm.Unwrap(self.ranges.p_max))
                      for j, jd in enumerate(drives.joints)]
        self.by_id = {u.joint.node: u for u in self.units}
        self.raw_ids = frozenset((drives.host_id,))
        self.enc_limit = drives.encoder_timeout_periods * rt.period_s * (1.0 + 1e-9)
        self._engaged = False
        self._arm_t: float | None = None
        self._torque = cm.TorqueCommand(self.ranges)
        self._unpack = cm.unpack_reply

    # -- frames in ----------------------------------------------------------------------
    def handle_raw(self, msg: can.Message, now: float) -> None:
        data = msg.data
        if msg.is_remote_frame or (len(data) != 8 and len(data) != 6):
            return                      # not a reply
        u = self.by_id.get(data[0])
        if u is None:
            return                      # another drive answering on this master id
        rep = self._unpack(data, self.ranges)
        k = u.to_joint
        self.host.joint_sample(u.j, k * (u.unwrap(rep.position) - u.zero), k * rep.velocity,
                               now)
        u.seen = now
        error = rep.error or 0
        u.error = error
        if not self._engaged or self.host.state not in _ENGAGED_STATES:
            return
        if error:
            node = u.joint.node
            self.host.drive_fault(f"drive_fault:{node}:{cm.error_name(error)}", node)
        elif self._arm_t is not None and now > self._arm_t:
            u.confirmed = True

    # -- arming -------------------------------------------------------------------------
    def may_arm(self, now: float) -> bool:
        bad = [u.joint.node for u in self.units if u.error or now - u.seen > self.enc_limit]
        if bad:
            log.warning("arm refused: CubeMars drive(s) %s silent or reporting an error",
                        ", ".join(map(str, bad)))
            return False
        return True

    def command(self, command: cp.ArmCommand, now: float) -> list[can.Message]:
        if command == cp.ArmCommand.ARM:
            for u in self.units:
                u.confirmed = False
            self._engaged = True
            self._arm_t = now
            return [cm.message(u.joint.node, cm.ENTER_MOTOR_MODE, timestamp=now)
                    for u in self.units]
        if command == cp.ArmCommand.DISARM:
            return self._exit(now)
        return []

    def _exit(self, now: float) -> list[can.Message]:
        self._engaged = False
        self._arm_t = None
        zero = self._torque.data(0.0)
        out = []
        for u in self.units:
            u.confirmed = False
            out.append(cm.message(u.joint.node, zero, timestamp=now))
            out.append(cm.message(u.joint.node, cm.EXIT_MOTOR_MODE, timestamp=now))
        return out

    def estop_frames(self, now: float) -> list[can.Message]:
        return self._exit(now)

    # -- supervision --------------------------------------------------------------------
    def check_streams(self, now: float, state: str) -> None:
        if state not in _ENGAGED_STATES:
            return
        for u in self.units:
            if now - u.seen > self.enc_limit:
                self.host.drive_fault(f"drive_stale:{u.joint.node}:reply", u.joint.node)
                return

    def supervise(self, now: float, before: str, state: str) -> list[can.Message]:
        if self._arm_t is not None and state in _ENGAGED_STATES:
            if all(u.confirmed for u in self.units):
                self._arm_t = None
            elif now - self._arm_t > self.drives.arm_timeout_s:
                u = next(x for x in self.units if not x.confirmed)
                log.error("CubeMars drive %d did not answer the enter-motor-mode frame "
                          "within %.3f s", u.joint.node, self.drives.arm_timeout_s)
                self.host.drive_fault(f"drive_state:{u.joint.node}:NO_REPLY", u.joint.node)
        if self._engaged and self.host.state in ("fault", "estop"):
            return self._exit(now)
        return []

    # -- torque -------------------------------------------------------------------------
    def torque_frames(self, tau: list[float], running: bool, now: float) -> list[can.Message]:
        out = []
        data = self._torque.data
        message = cm.message
        for u, value in zip(self.units, tau, strict=True):
            jd = u.joint
            m = jd.direction * value / jd.gear_ratio if running else 0.0
            lim = jd.torque_limit_nm
            m = lim if m > lim else -lim if m < -lim else (m if m == m else 0.0)
            out.append(message(jd.node, data(m), timestamp=now))
        return out

    def shutdown_frames(self, now: float) -> list[can.Message]:
        return self._exit(now)

    @classmethod
    def command_frames(cls, drives: CubeMarsDrivesConfig) -> tuple[CommandFrame, ...]:
        # every frame to a drive (command, enter and exit motor mode) is on its CAN id
        return tuple(CommandFrame(f"cubemars_{j.node}", j.node, False) for j in drives.joints)

    @classmethod
    def receive_ids(cls, drives: CubeMarsDrivesConfig, bus: cp.BusConfig) -> list[int]:
        return [drives.host_id]
