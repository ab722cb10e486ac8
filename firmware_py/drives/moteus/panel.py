"""The console's drive panel of moteus servos on CAN FD."""

from __future__ import annotations

import math
import struct

import can

import can_protocol as cp
import can_protocol.moteus as mo
from firmware_py.config.drives import DrivesConfig
from firmware_py.monitor.drives import DriveAdapter, DriveState, JointSink

__all__ = ["MoteusPanel", "PANEL", "moteus_command"]


#: the head of the controller's torque command (mode 10, then the feed-forward torque as
#: float32; ``can_protocol.moteus.TorqueCommand``)
_MOTEUS_TORQUE_HEAD = (mo.block_header(mo.WRITE, mo.INT8, mo.Register.MODE, 1)
                       + bytes((mo.Mode.POSITION,))
                       + mo.block_header(mo.WRITE, mo.F32,
                                         mo.Register.COMMAND_FEEDFORWARD_TORQUE, 1))
_F32 = struct.Struct("<f")
_MOTEUS_FAULTED = (mo.Mode.FAULT, mo.Mode.TIMEOUT)


class MoteusPanel(DriveAdapter):
    """moteus servos on CAN FD: their replies to the controller's query (mode by name,
    fault code by name, position, velocity, torque) and the controller's commands to them
    (torque with the feed-forward value, stop, query alone).

    Joint side as the controller's family (docs/drives.md): angle ``direction * (pos -
    zero_offset_turns) * 2 pi / gear_ratio``, applied joint torque ``direction *
    gear_ratio * torque``; the panel shows the servo's own (motor-side) values."""

    family = "moteus"
    layout = "servo"
    foxglove = "firmware_py.drives.moteus.foxglove:MoteusChannels"
    raw_extended = True
    fd = True

    def __init__(self, bus: cp.BusConfig, drives: DrivesConfig | None, sink: JointSink) -> None:
        super().__init__(bus, drives, sink)
        if drives is None or not drives.joints:
            raise ValueError("the moteus drive panel needs the [drives] table (--config F)")
        hid = drives.host_id
        self.joints = list(drives.joints)
        self.reply_of = {mo.arbitration_id(hid, jd.node, prefix=jd.can_prefix): j
                         for j, jd in enumerate(self.joints)}
        self.command_of = {mo.arbitration_id(jd.node, hid, reply=True, prefix=jd.can_prefix): j
                           for j, jd in enumerate(self.joints)}
        self.drives = [DriveState(f"servo {j} (id {jd.node})") for j, jd in enumerate(self.joints)]
        self.raw_ids = frozenset(self.reply_of) | frozenset(self.command_of)
        #: replies whose registers are not the query's (another host's, a bad frame)
        self.unparsed = 0

    def stream_name(self, arbitration_id: int) -> str:
        j = self.reply_of.get(arbitration_id)
        if j is not None:
            return f"moteus{j}_reply"
        return f"moteus{self.command_of.get(arbitration_id)}_command"

    def on_raw(self, msg: can.Message, t: float) -> None:
        if msg.is_remote_frame:
            return
        data = bytes(msg.data)
        j = self.reply_of.get(msg.arbitration_id)
        if j is None:
            j = self.command_of[msg.arbitration_id]
            jd = self.joints[j]
            text, ff = moteus_command(data)
            self.drives[j].command = text
            # a stop or a query alone asks for no torque: 0 on the plot
            self.sink.torque_commanded(j, jd.direction * jd.gear_ratio * ff, t)
            return
        try:
            st = mo.parse_state(data)
        except ValueError:
            st = None
        if st is None:
            self.unparsed += 1
            return
        d, jd = self.drives[j], self.joints[j]
        fault = mo.fault_name(st.fault) if st.fault else ""
        if st.mode == mo.Mode.TIMEOUT and not fault:
            fault = "watchdog timeout"
        if fault and fault != d.errors:
            # a stop clears the servo's fault: the panel keeps the last one
            d.last_fault = f"{fault} at {t:.3f} s"
        self._set(d, t, mo.mode_name(st.mode), fault, st.mode in _MOTEUS_FAULTED)
        d.position_rev, d.velocity_rev_s, d.torque_nm = st.position, st.velocity, st.torque
        k = jd.direction * 2.0 * math.pi / jd.gear_ratio
        self.sink.joint_angle(j, k * (st.position - jd.zero_offset_turns), t)
        self.sink.torque_applied(j, jd.direction * jd.gear_ratio * st.torque, t)


def moteus_command(data: bytes) -> tuple[str, float]:
    """What a command frame to a servo asks for, in a few words, and its feed-forward
    torque [N m, motor side] (0 without one)."""
    if data.startswith(_MOTEUS_TORQUE_HEAD) and len(data) >= len(_MOTEUS_TORQUE_HEAD) + 4:
        ff = _F32.unpack_from(data, len(_MOTEUS_TORQUE_HEAD))[0]
        return f"torque {ff:+.4f} N m", ff
    if data.startswith(mo.STOP):
        return "stop", 0.0
    if data.startswith(mo.QUERY):
        return "query", 0.0
    try:
        writes = {s.register: s.value for s in mo.parse(data) if s.kind == mo.WRITE}
    except ValueError:
        return "unparsed", 0.0
    ff = writes.get(mo.Register.COMMAND_FEEDFORWARD_TORQUE, 0.0)
    mode = writes.get(mo.Register.MODE)
    return (f"mode {mo.mode_name(int(mode))}" if mode is not None else "other"), ff



PANEL = MoteusPanel
