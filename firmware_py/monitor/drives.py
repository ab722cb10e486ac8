"""Drive panels, one small adapter per drive family.

An adapter reads the frames of its family and names the drives' states and errors. It
gets contract frames already decoded (:meth:`DriveAdapter.on_frame`) and the raw frames
of :attr:`DriveAdapter.raw_ids` (:meth:`DriveAdapter.on_raw`), and reports joint angles
and applied torques to the model through a :class:`JointSink`. A new family is one more
subclass in the family's folder (``firmware_py/drives/<family>/panel.py``), found through
the family's registry entry (:mod:`can_protocol.families`, its ``panel``). Pure: times
come in as arguments.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, Protocol

import can

import can_protocol as cp
from can_protocol import families
from firmware_py.config.drives import DrivesConfig

__all__ = ["DriveRow", "JointSink", "DriveState", "DriveAdapter", "make_adapter"]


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
class DriveState:
    """What a panel keeps of one drive between frames."""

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
    #: the drive table's columns on the console: ``"power"`` (state, torque, current,
    #: bus voltage) or ``"servo"`` (mode, position, velocity, torque, last command)
    layout: str = "power"
    #: whether the drives' state changes go to the recorder's log (a family whose states
    #: the contract's frames already log says no)
    logs_events: bool = True
    #: ``"module:Class"`` of the family's own Foxglove channels
    #: (:class:`firmware_py.foxglove.convert.DriveChannels`, built with the panel); None:
    #: none beyond the joints
    foxglove: str | None = None

    def __init__(self, bus: cp.BusConfig, drives: DrivesConfig | None, sink: JointSink) -> None:
        self.bus = bus
        self.sink = sink
        self.drives: list[DriveState] = []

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

    def _set(self, drive: DriveState, t: float, state: str, errors: str, faulted: bool) -> None:
        if (state, errors) != (drive.state, drive.errors) and drive.seen > -math.inf:
            self.sink.event(t, f"{drive.name}: {drive.state} -> {state}"
                               + (f" ({errors})" if errors else ""))
        drive.state, drive.errors, drive.faulted, drive.seen = state, errors, faulted, t


def make_adapter(bus: cp.BusConfig, drives: DrivesConfig | None, sink: JointSink
                 ) -> DriveAdapter:
    """The panel of ``drives``' family (``sphere`` without a ``[drives]`` table)."""
    kind = drives.kind if drives is not None else "sphere"
    try:
        panel = families.entry(kind).load("panel")
    except families.UnknownFamily as exc:
        raise ValueError(f"drives.kind: no drive panel: {exc}") from None
    return panel(bus, drives, sink)
