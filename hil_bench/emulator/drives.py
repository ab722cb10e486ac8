"""The emulated drives of one family, and what they may call on the emulator core.

:class:`~hil_bench.emulator.core.EmulatorCore` holds one :class:`EmulatedDrives` (the
family's, from its registry entry, :mod:`can_protocol.families`) and calls it at fixed
points: a frame of the family's own framing arrives (:meth:`EmulatedDrives.handle_raw`),
a frame of the contract the family consumes (:meth:`EmulatedDrives.contract_handlers`),
each lock-step period begins and ends (:meth:`~EmulatedDrives.before_advance`,
:meth:`~EmulatedDrives.after_advance`), the drives' encoder and status frames are due.
The plant integration steps the drive models (:attr:`EmulatedDrives.models`) and, where
the family has them, fills the compiled fine steps' rows
(:meth:`~EmulatedDrives.fine_rows`). The core offers a family exactly
:class:`EmulatorHost`.
"""

from __future__ import annotations

import logging
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from typing import Any, ClassVar, Protocol

import can
import numpy as np

import can_protocol as cp
from firmware_py.config.typed import ConfigError
from hil_bench.emulator.drive_faults import DriveFault, DriveFaultSchedule

__all__ = ["DriveModel", "EmulatorHost", "EmulatedDrives", "FineRows"]

log = logging.getLogger(__name__)

#: The fine steps' drive rows, 1-d views: torque, target, in closed loop (1.0), clamp.
FineRows = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


class DriveModel(Protocol):
    """One emulated drive as the plant integration steps it."""

    @property
    def state(self) -> str:
        """``"closed_loop"`` while it delivers torque (the robot is released when every
        drive is), anything else otherwise."""

    @property
    def watchdog_deadline(self) -> float:
        """When its watchdog stops the torque unless a command comes [s] (inf: never)."""

    @property
    def last_command(self) -> float:
        """When its last torque command (or feed) came [s]."""

    @property
    def tripped_at(self) -> float | None:
        """When its watchdog last stopped the torque [s] (None: never)."""

    def step(self, now: float, dt: float) -> float:
        """Advance over ``[now - dt, now]``; the joint torque [N m]."""

    def applied(self) -> float:
        """The joint torque acting now [N m]."""


class EmulatorHost(Protocol):
    """What emulated drives may call on the emulator core, and nothing else."""

    @property
    def t(self) -> float:
        """The emulator's time [s]."""

    @property
    def t_release(self) -> float | None:
        """When the robot was released (None while held) [s]."""

    @property
    def plant_y(self) -> np.ndarray:
        """The plant's state (13,), live (joint angles at 9, 10, rates at 11, 12)."""

    def silent(self, now: float) -> bool:
        """Whether the bench's ``stop_answering`` fault acts at ``now``."""

    def command_taken(self) -> None:
        """Count one torque command taken by a drive."""

    def maybe_release(self, now: float) -> None:
        """Release the robot if every drive is in closed loop (once)."""

    def emit(self, out: list[can.Message], stream: str, msg: can.Message, t: float) -> None:
        """Append ``msg`` to ``out`` through the bench's fault injector (stream
        ``stream``: ``"encoder"``, ``"motor_status"``)."""

    def contract_sender(self) -> cp.Sender:
        """The emulator's sender of the sphere contract."""


class EmulatedDrives(ABC):
    """The robot's drives of one family, bound to one emulator core.

    A subclass sets :attr:`models` (one per joint, joint 1 first), :attr:`nodes`,
    :attr:`held`, the periods of its cyclic frames, and overrides what its drives do.
    """

    #: The family's fault class (its ``[<family>_emulator] faults`` entries); None: the
    #: family has no drive faults to inject.
    fault_type: ClassVar[type[DriveFault] | None] = None
    #: How the log names a drive of the family (``"ODrive node"``).
    label: ClassVar[str] = "drive"
    #: The scenario's table of the emulated drives' own settings (``"odrive_emulator"``)
    #: and its dataclass (its defaults when the scenario has none); None: no table.
    table: ClassVar[str | None] = None
    config_type: ClassVar[type | None] = None

    def __init__(self, scenario: Any, host: EmulatorHost) -> None:
        self.scenario = scenario
        self.host = host
        self.models: Sequence[DriveModel] = ()
        self.nodes: tuple[int, ...] = ()
        #: drives without lag or delay: the plant takes one RK4 call per span
        self.held = False
        #: periods of the drives' own encoder and status frames [s] (inf: none)
        self.encoder_period = float("inf")
        self.status_period = 1e9
        self.schedule = DriveFaultSchedule((), (), "drives")

    # -- configuration checks -----------------------------------------------------------
    @staticmethod
    def two_joints(scenario: Any, kind: str) -> Any:
        """The scenario's ``[drives]`` table, a ConfigError unless it is family
        ``kind``'s with two joints."""
        drives = getattr(scenario, "drives", None)
        if drives is None or drives.kind != kind or len(drives.joints) != 2:
            raise ConfigError(f"drives: the {kind} emulator needs [drives] kind = "
                              f"\"{kind}\" with two [[drives.joints]]")
        return drives

    def own_config(self) -> Any:
        """The scenario's :attr:`table` (the emulated drives' own settings), or the
        defaults of :attr:`config_type` when the scenario has none."""
        assert self.table is not None and self.config_type is not None
        return getattr(self.scenario, self.table, None) or self.config_type()

    def set_faults(self, faults: Sequence[DriveFault], table: str, what: str) -> None:
        """The injected faults of the family's emulator table ``table``."""
        self.schedule = DriveFaultSchedule(faults, self.nodes, table, what)

    @property
    def injected_at(self) -> dict[int, float]:
        """Bus time each node's last injected fault started at [s]."""
        return self.schedule.injected_at

    # -- faults -------------------------------------------------------------------------
    def fault_active(self, kind: str, node: int) -> bool:
        """Whether an injected fault ``kind`` acts on ``node`` now (plant time)."""
        host = self.host
        t_release = host.t_release
        if t_release is None or not self.schedule.faults:
            return False
        return self.schedule.active(kind, node, host.t - t_release)

    def inject(self, now: float) -> None:
        """Start the injected faults due by ``now`` (:meth:`start_fault` each)."""
        t_release = self.host.t_release
        if t_release is None:
            return
        t = now - t_release        # plant time at ``now`` (the plant is not there yet)
        for f in self.schedule.starting(t, now):
            self.start_fault(f, now)
            log.info("injected %s on %s %d at plant time %.4f s", f.kind, self.label,
                     f.node, t)

    def start_fault(self, fault: DriveFault, now: float) -> None:
        """What an injected fault does to its drive when it starts (a latched error);
        faults that act while active are asked with :meth:`fault_active`."""
        return None

    # -- frames in ----------------------------------------------------------------------
    def raw_handler(self) -> Callable[[can.Message, float], bool] | None:
        """The handler of frames of the family's own framing, tried before the contract's
        receiver (True: the frame was the family's); None: the family has none."""
        return None

    def contract_handlers(self) -> dict[type, Callable[[Any, float], None]]:
        """Handlers for frame types of the sphere contract the drives consume."""
        return {}

    # -- frames out ---------------------------------------------------------------------
    def before_advance(self, now: float) -> list[can.Message]:
        """At the start of each advance to ``now``: the frames that go first (answers to
        requests taken since the last one)."""
        return []

    def after_advance(self, now: float) -> None:
        """At the end of each advance to ``now``."""
        return None

    def encoder_frames(self, t: float, out: list[can.Message]) -> None:
        """The drives' encoder frames due at ``t`` (every :attr:`encoder_period`)."""
        return None

    def status_frames(self, t: float, out: list[can.Message]) -> None:
        """The drives' status frames due at ``t`` (every :attr:`status_period`)."""
        return None

    # -- the compiled fine steps --------------------------------------------------------
    @abstractmethod
    def fine_limits(self) -> tuple[Sequence[float] | float, Sequence[float] | float, float]:
        """The fine steps' constants: clamp (motor side), factor to the joint torque, and
        the current loop's lag [s] (used only where :meth:`fine_rows` fills the rows)."""

    def fine_rows(self, t: float, t_end: float, rows: FineRows) -> bool:
        """Fill the fine steps' rows for ``[t, t_end]``; False (rows untouched or not
        used) when the span needs the general loop (the default: always)."""
        return False

    def fine_done(self, reached: list[float]) -> None:
        """The torques the fine steps reached, back into the drive models."""
        return None

    # -- edges --------------------------------------------------------------------------
    @classmethod
    def receive_filters(cls, scenario: Any) -> list[dict[str, int]]:
        """Kernel receive filters of the emulator with these drives: their frames and the
        controller's status, step-done and E-stop frames of the contract."""
        return contract_filters(scenario)


def contract_filters(scenario: Any) -> list[dict[str, int]]:
    """The contract frames every emulator receives: the controller's status, step-done
    and E-stop frames."""
    bus = getattr(scenario, "bus", None) or cp.BusConfig()
    F = cp.Function
    ids = sorted({cp.frame_id(bus, f, bus.controller)
                  for f in (F.CONTROLLER_STATUS, F.STEP_DONE, F.ESTOP)})
    return [{"can_id": i, "can_mask": 0x7FF, "extended": False} for i in ids]
