"""The drive panel of CubeMars AK drives in MIT mode (one adapter of
:mod:`firmware_py.monitor.drives`).

The replies on the master id (byte 0 the motor id) give the error code by name, the
output shaft's position (as the drive reports it, wrapped), velocity and torque; the
controller's frames to each motor id give what was last asked (a torque, enter or exit
motor mode, set zero) and the mode the drive was told to be in, which the replies do not
carry. Joint side as the controller's family (docs/drives.md): angle ``direction *
(unwrapped position - 2 pi zero_offset_turns) / gear_ratio``, applied joint torque
``direction * gear_ratio * torque``.
"""

from __future__ import annotations

import math

import can

import can_protocol as cp
import can_protocol.cubemars as cm
from firmware_py.config.drives import DrivesConfig
from firmware_py.monitor.drives import DriveAdapter, DriveState, JointSink

__all__ = ["CubeMarsPanel", "PANEL", "describe_command"]

_TWO_PI = 2.0 * math.pi
_SPECIAL = {cm.ENTER_MOTOR_MODE: ("enter motor mode", "MOTOR_MODE"),
            cm.EXIT_MOTOR_MODE: ("exit motor mode", "REST"),
            cm.SET_ZERO: ("set zero", None)}


class CubeMarsPanel(DriveAdapter):
    """CubeMars AK drives: replies (error by name, position, velocity, torque) and the
    controller's commands to them."""

    family = "cubemars"
    layout = "servo"
    foxglove = "firmware_py.drives.cubemars.foxglove:CubeMarsChannels"

    def __init__(self, bus: cp.BusConfig, drives: DrivesConfig | None, sink: JointSink) -> None:
        super().__init__(bus, drives, sink)
        if drives is None or not drives.joints:
            raise ValueError("the cubemars drive panel needs the [drives] table (--config F)")
        self.ranges = cm.MODELS[drives.actuator]
        self.master_id = drives.host_id
        self.joints = list(drives.joints)
        self.joint_of = {jd.node: j for j, jd in enumerate(self.joints)}
        self.drives = [DriveState(f"AK {j} (id {jd.node})") for j, jd in enumerate(self.joints)]
        self.unwrap = [cm.Unwrap(self.ranges.p_max) for _ in self.joints]
        #: the mode each drive was last told to be in (the replies do not say)
        self.mode = ["REST"] * len(self.joints)
        self.raw_ids = frozenset(self.joint_of) | {self.master_id}
        #: replies of a motor id that is none of the drives', or of a length not 6 or 8
        self.unparsed = 0

    def stream_name(self, arbitration_id: int) -> str:
        if arbitration_id == self.master_id:
            return "cubemars_reply"
        return f"cubemars{self.joint_of[arbitration_id]}_command"

    def on_raw(self, msg: can.Message, t: float) -> None:
        if msg.is_remote_frame:
            return
        data = bytes(msg.data)
        fid = msg.arbitration_id
        if fid != self.master_id:
            self._command(self.joint_of[fid], data, t)
            return
        j = self.joint_of.get(data[0]) if data else None
        if j is None or len(data) not in (6, 8):
            self.unparsed += 1
            return
        rep = cm.unpack_reply(data, self.ranges)
        d, jd = self.drives[j], self.joints[j]
        error = cm.error_name(rep.error) if rep.error else ""
        if error and error != d.errors:
            d.last_fault = f"{error} at {t:.3f} s"
        self._set(d, t, self.mode[j], error, bool(error))
        d.position_rev = rep.position / _TWO_PI
        d.velocity_rev_s = rep.velocity / _TWO_PI
        d.torque_nm = rep.torque
        k = jd.direction / jd.gear_ratio
        self.sink.joint_angle(j, k * (self.unwrap[j](rep.position)
                                      - _TWO_PI * jd.zero_offset_turns), t)
        self.sink.torque_applied(j, jd.direction * jd.gear_ratio * rep.torque, t)

    def _command(self, j: int, data: bytes, t: float) -> None:
        d, jd = self.drives[j], self.joints[j]
        d.command, ff = describe_command(data, self.ranges)
        mode = _SPECIAL[data][1] if data in _SPECIAL else None
        if mode is not None and mode != self.mode[j]:
            self.sink.event(t, f"{d.name}: {self.mode[j]} -> {mode} (commanded)")
            self.mode[j] = mode
            d.state = mode
        if ff == ff:
            self.sink.torque_commanded(j, jd.direction * jd.gear_ratio * ff, t)


def describe_command(data: bytes, ranges: cm.Ranges) -> tuple[str, float]:
    """What a frame to a drive asks for, in a few words, and its feed-forward torque
    [N m, output shaft] (0 for a special frame; NaN for a frame that is not 8 bytes)."""
    special = _SPECIAL.get(data)
    if special is not None:
        return special[0], 0.0
    if len(data) != 8:
        return "unparsed", math.nan
    c = cm.unpack_command(data, ranges)
    return f"torque {c.torque:+.4f} N m" + (
        f", kp {c.kp:.3g} kd {c.kd:.3g}" if c.kp or c.kd else ""), c.torque


PANEL = CubeMarsPanel
