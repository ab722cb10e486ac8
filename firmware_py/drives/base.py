"""The interface between the controller core and a drive family.

The core (the *host*) offers a family exactly :class:`DriveHost`: the supervisor's state,
a joint sample for the estimator, a fault named by the drive, a stream of the family's
own marked fresh, and the core's sender of the sphere contract (for a family whose frames
are the contract's). The family answers the calls of :class:`DriveFamily`; every
``*_frames`` method and :meth:`DriveFamily.command` return the frames to send, the core
puts them on the bus in order. A family may never raise torque on its own: torque leaves
only in :meth:`DriveFamily.torque_frames` and only with ``running`` true.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import can

import can_protocol as cp
from firmware_py.config.drives import DrivesConfig
from firmware_py.config.typed import ConfigError

__all__ = ["CommandFrame", "DriveHost", "DriveFamily", "check_two_joints"]


class DriveHost(Protocol):
    """What a drive family may call on the controller core, and nothing else."""

    @property
    def state(self) -> str:
        """The supervisor's state (``"init"``, ``"ready"``, ``"armed"``, ``"running"``,
        ``"fault"``, ``"estop"``)."""

    def joint_sample(self, j: int, q: float, dq: float, now: float) -> None:
        """Joint ``j``'s angle [rad] and rate [rad/s] in the model's coordinates, received
        at ``now`` [s] (the estimator's next sample; stream ``encoder_<j>`` fresh)."""

    def drive_fault(self, reason: str, node: int) -> None:
        """A fault named by the drive (``<what>:<node>:<detail>``): zero torque from the
        next tick."""

    def stream_fresh(self, stream: str, now: float) -> None:
        """Mark one of the family's own :attr:`DriveFamily.streams` fresh at ``now``."""

    def contract_sender(self) -> cp.Sender:
        """The core's sender of the sphere contract (its alive counters are the core's)."""


def check_two_joints(drives: DrivesConfig) -> None:
    """ConfigError unless ``[[drives.joints]]`` gives the ball robot's two joints."""
    if len(drives.joints) != 2:
        raise ConfigError(f"drives.joints: the ball robot has two joints, got "
                          f"{len(drives.joints)} [[drives.joints]] tables (kind = "
                          f"{drives.kind!r} needs one per joint, docs/drives.md)")


@dataclass(frozen=True)
class CommandFrame:
    """A frame id on which the controller sends commands to a drive, outside the sphere
    contract's DBC (what a replay compares byte for byte, every frame in order)."""

    name: str
    arbitration_id: int
    extended: bool


class DriveFamily(ABC):
    """One drive family bound to one controller core."""

    #: Arbitration ids the core hands to :meth:`handle_raw` before its own receiver.
    raw_ids: frozenset[int] = frozenset()
    #: Whether :attr:`raw_ids` are 29-bit (extended) ids; an 11-bit frame with the same
    #: number is not the family's.
    raw_extended: bool = False
    #: Whether the family's frames are CAN FD (the bus is then opened FD capable).
    fd: bool = False
    #: Whether the drives check the contract's MACs (docs/drives.md, the trust boundary):
    #: only drives that speak the contract itself can.
    checks_mac: bool = False
    #: Extra supervisor streams the family keeps fresh (:meth:`DriveHost.stream_fresh`):
    #: the controller is ``ready`` (armable) only while they are.
    streams: tuple[str, ...] = ()

    def __init__(self, drives: DrivesConfig, config: Any, host: DriveHost) -> None:
        self.drives = drives
        self.config = config
        self.host = host

    @classmethod
    def check_config(cls, drives: DrivesConfig, config: Any) -> None:
        """Raise :class:`~firmware_py.config.typed.ConfigError` naming ``drives.<key>`` if
        the family cannot run ``drives`` in ``config``; called when the file is loaded
        (:func:`firmware_py.config.controller.check_drives`) and by the constructor."""
        return None

    def contract_handlers(self) -> dict[type, Callable[[Any, float], None]]:
        """Handlers for frame types of the sphere contract this family consumes (bound
        once, when the core builds its routes)."""
        return {}

    def handle_raw(self, msg: can.Message, now: float) -> None:
        """A frame whose id is in :attr:`raw_ids`, received at ``now`` [s]."""
        return None

    def may_arm(self, now: float) -> bool:
        """Whether the drives can be armed now (the start checks have passed)."""
        return True

    @abstractmethod
    def command(self, command: cp.ArmCommand, now: float) -> list[can.Message]:
        """Frames of the controller's ARM / DISARM / RELEASE_ESTOP to the drives."""

    def estop_frames(self, now: float) -> list[can.Message]:
        """Frames when the controller enters E-stop (drives that do not act on the
        contract's EStop frame themselves need one of their own)."""
        return []

    def check_streams(self, now: float, state: str) -> None:
        """Before the supervisor's own update: the drives' streams (a loss is then
        named by the drive, not as a stale sensor)."""
        return None

    @abstractmethod
    def supervise(self, now: float, before: str, state: str) -> list[can.Message]:
        """After the supervisor's update (``before`` -> ``state`` this tick): timeouts,
        and the frames that take the drives down after a fault."""

    @abstractmethod
    def torque_frames(self, tau: list[float], running: bool, now: float) -> list[can.Message]:
        """The period's torque commands for joint torques ``tau`` [N m]; zero torque
        unless ``running``."""

    @abstractmethod
    def shutdown_frames(self, now: float) -> list[can.Message]:
        """Frames of a clean exit: zero torque, drives disarmed."""

    @classmethod
    def command_frames(cls, drives: DrivesConfig) -> tuple[CommandFrame, ...]:
        """The ids on which this family commands its drives (its own framing, not the
        sphere contract's), the one sent every period first; empty for a family whose
        commands are the contract's DBC messages."""
        return ()

    @classmethod
    def receive_ids(cls, drives: DrivesConfig, bus: cp.BusConfig) -> list[int]:
        """Ids the controller must receive for this family (kernel filters), besides the
        IMU, bench and own frames of the contract."""
        return []
