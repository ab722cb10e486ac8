"""The console's drive panel of ODrive axes on CANSimple."""

from __future__ import annotations

import math

import can

import can_protocol as cp
import can_protocol.odrive as od
from firmware_py.config.drives import DrivesConfig
from firmware_py.monitor.drives import DriveAdapter, DriveState, JointSink

__all__ = ["ODrivePanel", "PANEL"]


class ODrivePanel(DriveAdapter):
    """ODrive axes on CANSimple: heartbeats (state, error bits), encoder estimates,
    torques, bus voltage and current."""

    family = "odrive"
    foxglove = "firmware_py.drives.odrive.foxglove:ODriveChannels"

    def __init__(self, bus: cp.BusConfig, drives: DrivesConfig | None, sink: JointSink) -> None:
        super().__init__(bus, drives, sink)
        if drives is None or not drives.joints:
            raise ValueError("the odrive drive panel needs the [drives] table (--config F)")
        self.fw = drives.firmware
        self.codecs = od.CODECS[self.fw]
        self.joints = list(drives.joints)
        self.joint_of = {jd.node: j for j, jd in enumerate(self.joints)}
        self.drives = [DriveState(f"axis {j} (node {jd.node})") for j, jd in enumerate(self.joints)]
        self.raw_ids = frozenset(i for jd in self.joints for i in od.node_ids(jd.node))

    def stream_name(self, arbitration_id: int) -> str:
        node, cmd = od.split_id(arbitration_id)
        j = self.joint_of.get(node, node)
        codec = self.codecs.get(cmd)
        return f"odrive{j}_{codec.name.lower() if codec else hex(cmd)}"

    def on_raw(self, msg: can.Message, t: float) -> None:
        if msg.is_remote_frame:
            return
        node, cmd = od.split_id(msg.arbitration_id)
        j = self.joint_of.get(node)
        codec = self.codecs.get(cmd)
        if j is None or codec is None or len(msg.data) != codec.dlc:
            return
        d, jd = self.drives[j], self.joints[j]
        values = codec.decode(bytes(msg.data))
        if cmd == od.Cmd.HEARTBEAT:
            errors = "+".join(od.error_names(values.axis_error, self.fw))
            try:
                state = od.AxisState(values.axis_state).name
            except ValueError:
                state = f"STATE_{values.axis_state}"
            self._set(d, t, state, errors, bool(values.axis_error))
        elif cmd == od.Cmd.GET_ENCODER_ESTIMATES:
            k = jd.direction * 2.0 * math.pi / jd.gear_ratio
            self.sink.joint_angle(j, k * (values.pos_estimate - jd.zero_offset_turns), t)
        elif cmd == od.Cmd.GET_TORQUES:
            # motor-side torque estimate, as the joint sees it through the gearbox
            d.torque_nm = values.torque_estimate
            self.sink.torque_applied(j, jd.direction * jd.gear_ratio * values.torque_estimate, t)
        elif cmd == od.Cmd.GET_BUS_VOLTAGE_CURRENT:
            d.bus_voltage_v, d.current_a = values.bus_voltage, values.bus_current
        elif cmd == od.Cmd.SET_INPUT_TORQUE:
            # the controller's motor-side command, as the joint sees it
            self.sink.torque_commanded(j, jd.direction * jd.gear_ratio * values.input_torque, t)



PANEL = ODrivePanel
