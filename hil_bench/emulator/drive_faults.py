"""Faults injected into emulated drives: the one dataclass and its schedule.

A family's emulator table (``[odrive_emulator] faults``, ``[moteus_emulator] faults``)
lists :class:`DriveFault` entries of the family's subclass, which names the kinds it
knows (:attr:`DriveFault.KINDS`); the emulated drives keep them in a
:class:`DriveFaultSchedule`, which says which are active at a plant time and which start
by it. What a kind does to the drive is the family's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar, TypeVar

from firmware_py.config.typed import ConfigError, require

__all__ = ["DriveFault", "DriveFaultSchedule"]

F = TypeVar("F", bound="DriveFault")


@dataclass(frozen=True)
class DriveFault:
    """One injected fault on the drive with node id ``node``, from plant time ``start_s``
    for ``duration_s`` (None: to the end; a latched fault stays anyway)."""

    #: The kinds of this family's faults (a subclass names them).
    KINDS: ClassVar[tuple[str, ...]] = ()

    kind: str
    node: int
    start_s: float = 0.0
    duration_s: float | None = None

    def __post_init__(self) -> None:
        require(self.kind in self.KINDS, "kind",
                f"{self.kind!r} is not one of {list(self.KINDS)}")
        require(self.start_s >= 0.0, "start_s", f"must be >= 0, got {self.start_s!r}")
        require(self.duration_s is None or self.duration_s > 0.0, "duration_s",
                f"must be > 0, got {self.duration_s!r}")

    def active(self, t: float) -> bool:
        """Whether the fault acts at plant time ``t`` [s]."""
        end = math.inf if self.duration_s is None else self.start_s + self.duration_s
        return self.start_s <= t < end

    @classmethod
    def parse(cls: type[F], spec: str, option: str) -> F:
        """``KIND:NODE[:START[:DURATION]]`` from the command line option ``option``."""
        parts = spec.split(":")
        if parts[0] not in cls.KINDS or len(parts) < 2:
            raise ConfigError(f"{option} {spec!r}: expected KIND:NODE[:START[:DURATION]] "
                              f"with KIND one of {list(cls.KINDS)}")
        try:
            return cls(kind=parts[0], node=int(parts[1]),
                       start_s=float(parts[2]) if len(parts) > 2 and parts[2] else 0.0,
                       duration_s=float(parts[3]) if len(parts) > 3 and parts[3] else None)
        except ValueError as exc:
            raise ConfigError(f"{option} {spec!r}: {exc}") from None


class DriveFaultSchedule:
    """The injected faults of one family's drives, against the plant's clock.

    ``faults`` from table ``table`` (for the error naming a node none of ``nodes``).
    """

    def __init__(self, faults: Sequence[DriveFault], nodes: Sequence[int], table: str,
                 what: str = "the drives' nodes") -> None:
        for f in faults:
            if f.node not in nodes:
                raise ConfigError(f"{table}.faults: node {f.node} is none of {what} "
                                  f"{list(nodes)}")
        self.faults = tuple(faults)
        self._started: set[int] = set()
        #: bus time each node's last fault started at [s]
        self.injected_at: dict[int, float] = {}

    def active(self, kind: str, node: int, t: float) -> bool:
        """Whether a fault ``kind`` acts on ``node`` at plant time ``t`` [s]."""
        return any(f.kind == kind and f.node == node and f.active(t) for f in self.faults)

    def starting(self, t: float, now: float) -> list[DriveFault]:
        """The faults that start by plant time ``t`` and have not started before (each
        once), recorded at bus time ``now``."""
        out = []
        for k, f in enumerate(self.faults):
            if k in self._started or not f.start_s <= t + 1e-9:
                continue
            self._started.add(k)
            self.injected_at[f.node] = now
            out.append(f)
        return out
