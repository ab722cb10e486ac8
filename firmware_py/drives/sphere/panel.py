"""The console's drive panel of the native family: the contract's Encoder and MotorStatus."""

from __future__ import annotations

from typing import Any

import can

import can_protocol as cp
from firmware_py.config.drives import DrivesConfig
from firmware_py.monitor.drives import DriveAdapter, DriveState, JointSink

__all__ = ["SpherePanel", "PANEL"]


class SpherePanel(DriveAdapter):
    """The contract's own motor controllers: Encoder and MotorStatus frames."""

    family = "sphere"
    logs_events = False

    def __init__(self, bus: cp.BusConfig, drives: DrivesConfig | None, sink: JointSink) -> None:
        super().__init__(bus, drives, sink)
        self.joint_of = {node: j for j, node in enumerate(bus.motors)}
        self.drives = [DriveState(f"motor {j} (node {n})") for j, n in enumerate(bus.motors)]

    def on_frame(self, frame: Any, t: float) -> None:
        j = self.joint_of.get(frame.node)
        if j is None:
            return
        if isinstance(frame, cp.Encoder):
            self.sink.joint_angle(j, frame.angle_rad, t)
        elif isinstance(frame, cp.MotorStatus):
            d = self.drives[j]
            fault = "" if frame.fault == cp.MotorFault.NONE else frame.fault.name
            self._set(d, t, frame.state.name, fault,
                      frame.state in (cp.MotorState.FAULT, cp.MotorState.ESTOP))
            d.torque_nm, d.current_a = frame.torque_nm, frame.current_a
            d.bus_voltage_v = frame.bus_voltage_v
            self.sink.torque_applied(j, frame.torque_nm, t)

    def on_raw(self, msg: can.Message, t: float) -> None:
        return None



PANEL = SpherePanel
