"""Drive panels, one small adapter per drive family.

An adapter reads the frames of its family and names the drives' states and errors. It
gets contract frames already decoded (:meth:`DriveAdapter.on_frame`) and the raw frames
of :attr:`DriveAdapter.raw_ids` (:meth:`DriveAdapter.on_raw`), and reports joint angles
and applied torques to the model through a :class:`JointSink`. A new family is one more
subclass and one entry in :data:`ADAPTERS`. Pure: times come in as arguments.
"""

from __future__ import annotations

import importlib
import math
import struct
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, Protocol

import can

import can_protocol as cp
import can_protocol.moteus as mo
import can_protocol.odrive as od
from firmware_py.config.drives import DrivesConfig

__all__ = ["DriveRow", "JointSink", "DriveAdapter", "SphereDrives", "ODriveDrives",
           "MoteusDrives", "ADAPTERS", "make_adapter"]


@dataclass(frozen=True)
class DriveRow:
    """One drive as the screen shows it."""

    name: str
    state: str
    errors: str
    torque_nm: float
    current_a: float
    bus_voltage_v: float
    age_s: float
    faulted: bool
    position_rev: float = math.nan      # motor side, as the drive reports it
    velocity_rev_s: float = math.nan
    command: str = ""                   # what the controller last sent the drive
    last_fault: str = ""                # the last fault seen, with its bus time


class JointSink(Protocol):
    """What an adapter reports to the model (joint 0 first)."""

    def joint_angle(self, joint: int, angle_rad: float, t: float) -> None: ...

    def torque_applied(self, joint: int, torque_nm: float, t: float) -> None: ...

    def torque_commanded(self, joint: int, torque_nm: float, t: float) -> None: ...

    def event(self, t: float, text: str) -> None: ...


@dataclass
class _Drive:
    name: str
    state: str = "-"
    errors: str = ""
    torque_nm: float = math.nan
    current_a: float = math.nan
    bus_voltage_v: float = math.nan
    seen: float = -math.inf
    faulted: bool = False
    position_rev: float = math.nan
    velocity_rev_s: float = math.nan
    command: str = ""
    last_fault: str = ""

    def row(self, now: float) -> DriveRow:
        return DriveRow(self.name, self.state, self.errors, self.torque_nm, self.current_a,
                        self.bus_voltage_v, now - self.seen, self.faulted,
                        self.position_rev, self.velocity_rev_s, self.command, self.last_fault)


class DriveAdapter(ABC):
    """The drive panel of one family."""

    family: str = ""
    raw_ids: frozenset[int] = frozenset()
    #: whether :attr:`raw_ids` are 29-bit ids (an 11-bit frame of the same number is not
    #: the family's)
    raw_extended: bool = False
    #: whether the family's frames are CAN FD (the console opens its bus FD capable)
    fd: bool = False

    def __init__(self, bus: cp.BusConfig, drives: DrivesConfig | None, sink: JointSink) -> None:
        self.bus = bus
        self.sink = sink
        self.drives: list[_Drive] = []

    def on_frame(self, frame: Any, t: float) -> None:
        """A decoded frame of the contract."""
        return None

    @abstractmethod
    def on_raw(self, msg: can.Message, t: float) -> None:
        """A frame whose id is in :attr:`raw_ids`."""

    def rows(self, now: float) -> list[DriveRow]:
        return [d.row(now) for d in self.drives]

    def stream_name(self, arbitration_id: int) -> str:
        """The streams panel's name of a raw id of this family."""
        return f"0x{arbitration_id:03X}"

    def _set(self, drive: _Drive, t: float, state: str, errors: str, faulted: bool) -> None:
        if (state, errors) != (drive.state, drive.errors) and drive.seen > -math.inf:
            self.sink.event(t, f"{drive.name}: {drive.state} -> {state}"
                               + (f" ({errors})" if errors else ""))
        drive.state, drive.errors, drive.faulted, drive.seen = state, errors, faulted, t


class SphereDrives(DriveAdapter):
    """The contract's own motor controllers: Encoder and MotorStatus frames."""

    family = "sphere"

    def __init__(self, bus: cp.BusConfig, drives: DrivesConfig | None, sink: JointSink) -> None:
        super().__init__(bus, drives, sink)
        self.joint_of = {node: j for j, node in enumerate(bus.motors)}
        self.drives = [_Drive(f"motor {j} (node {n})") for j, n in enumerate(bus.motors)]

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


class ODriveDrives(DriveAdapter):
    """ODrive axes on CANSimple: heartbeats (state, error bits), encoder estimates,
    torques, bus voltage and current."""

    family = "odrive"

    def __init__(self, bus: cp.BusConfig, drives: DrivesConfig | None, sink: JointSink) -> None:
        super().__init__(bus, drives, sink)
        if drives is None or not drives.joints:
            raise ValueError("the odrive drive panel needs the [drives] table (--config F)")
        self.fw = drives.firmware
        self.codecs = od.CODECS[self.fw]
        self.joints = list(drives.joints)
        self.joint_of = {jd.node: j for j, jd in enumerate(self.joints)}
        self.drives = [_Drive(f"axis {j} (node {jd.node})") for j, jd in enumerate(self.joints)]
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


#: the head of the controller's torque command (mode 10, then the feed-forward torque as
#: float32; ``can_protocol.moteus.TorqueCommand``)
_MOTEUS_TORQUE_HEAD = (mo.block_header(mo.WRITE, mo.INT8, mo.Register.MODE, 1)
                       + bytes((mo.Mode.POSITION,))
                       + mo.block_header(mo.WRITE, mo.F32,
                                         mo.Register.COMMAND_FEEDFORWARD_TORQUE, 1))
_F32 = struct.Struct("<f")
_MOTEUS_FAULTED = (mo.Mode.FAULT, mo.Mode.TIMEOUT)


class MoteusDrives(DriveAdapter):
    """moteus servos on CAN FD: their replies to the controller's query (mode by name,
    fault code by name, position, velocity, torque) and the controller's commands to them
    (torque with the feed-forward value, stop, query alone).

    Joint side as the controller's family (docs/drives.md): angle ``direction * (pos -
    zero_offset_turns) * 2 pi / gear_ratio``, applied joint torque ``direction *
    gear_ratio * torque``; the panel shows the servo's own (motor-side) values."""

    family = "moteus"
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
        self.drives = [_Drive(f"servo {j} (id {jd.node})") for j, jd in enumerate(self.joints)]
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
            text, ff = _moteus_command(data)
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


def _moteus_command(data: bytes) -> tuple[str, float]:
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


#: family -> adapter class, or ``"module:Class"`` of one imported when chosen
ADAPTERS: dict[str, type[DriveAdapter] | str] = {
    "sphere": SphereDrives, "odrive": ODriveDrives, "moteus": MoteusDrives,
    "cubemars": "firmware_py.drives.cubemars.panel:CubeMarsDrives"}


def make_adapter(bus: cp.BusConfig, drives: DrivesConfig | None, sink: JointSink
                 ) -> DriveAdapter:
    """The adapter of ``drives.kind`` (``sphere`` without a ``[drives]`` table)."""
    kind = drives.kind if drives is not None else "sphere"
    if kind not in ADAPTERS:
        raise ValueError(f"drives.kind {kind!r} has no drive panel; known: {sorted(ADAPTERS)}")
    cls = ADAPTERS[kind]
    if isinstance(cls, str):
        module, _, name = cls.partition(":")
        cls = getattr(importlib.import_module(module), name)
    return cls(bus, drives, sink)
