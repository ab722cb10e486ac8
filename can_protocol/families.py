"""Drive families by name: one entry per family, with what each end of the bus needs.

A drive family is a plugin. Its :class:`FamilyEntry` names, as lazy ``"module:attr"``
strings (or the objects themselves), the parts every user of the family finds through
this one registry:

==============  ===========================================================================
``controller``  the controller-side family (``firmware_py.drives.base.DriveFamily``)
``config``      its ``[drives]`` schema (a ``firmware_py.config.drives.DrivesConfig``
                subclass, built and validated when the file is loaded)
``emulator``    the emulated drives (``hil_bench.emulator.drives.EmulatedDrives``)
``panel``       the console's drive panel (``firmware_py.monitor.drives.DriveAdapter``)
``budget``      its bus-load schedule (:class:`BusLoadSchedule`, for ``can-protocol
                busload``)
==============  ===========================================================================

plus ``fd`` (the family's frames are CAN FD: the bus is opened FD capable). The entry
itself imports nothing: each side resolves only the part it uses (:meth:`FamilyEntry.load`),
so ``can_protocol`` stays free of the controller and the bench, and a family named by no
file is never imported.

Families are found the way python-can finds its interfaces: the built-in table
:data:`BUILTIN`, then the entry-point group :data:`ENTRY_POINT_GROUP` (an entry point's
value is ``"module:attr"`` of a :class:`FamilyEntry`; its name is the family's), then what
:func:`register` added at run time. docs/drives.md, "Adding a drive family", walks
through one.
"""

from __future__ import annotations

import argparse
import importlib
from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import Any, Literal, Protocol

__all__ = ["ENTRY_POINT_GROUP", "BUILTIN", "BusLoadSchedule", "FamilyEntry", "UnknownFamily",
           "entry", "names", "register", "unregister", "resolve"]

#: The entry-point group a package outside this one registers its families in.
ENTRY_POINT_GROUP = "sphere_hil.drive_families"

Part = Literal["controller", "config", "emulator", "panel", "budget"]


class UnknownFamily(ValueError):
    """A family name no entry has, or a part of an entry that cannot be imported."""


class BusLoadSchedule(Protocol):
    """A family's part of ``can-protocol busload``: its own options, and the worst-case
    load of its frames (and the contract's that stay on the bus) as the JSON result of
    :func:`can_protocol.budget.busload`."""

    def add_arguments(self, group: argparse._ArgumentGroup) -> None:
        """Add the family's own options (shown in the family's group of ``--help``)."""

    def busload(self, args: argparse.Namespace) -> dict[str, Any]:
        """The result for ``args`` (``rate``, ``schedule``, ``bitrate``, ``fd``,
        ``data_bitrate`` and the family's options); ValueError for a combination the
        family cannot run (the message is the command line's error)."""


def resolve(target: Any) -> Any:
    """``target`` itself, or the object a ``"module:attr"`` string names (imported now)."""
    if not isinstance(target, str):
        return target
    module_name, sep, attr = target.partition(":")
    if not sep or not module_name or not attr:
        raise ValueError(f"expected 'module:attr', got {target!r}")
    obj: Any = importlib.import_module(module_name)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


@dataclass(frozen=True)
class FamilyEntry:
    """One drive family: its name and the lazy targets of its parts (see the module)."""

    name: str
    controller: Any
    config: Any
    emulator: Any
    panel: Any
    budget: Any
    fd: bool = False

    def load(self, part: Part) -> Any:
        """The object of ``part``, imported now; :class:`UnknownFamily` (naming the
        family and the module) when it cannot be imported."""
        target = getattr(self, part)
        try:
            return resolve(target)
        except (ImportError, AttributeError) as exc:
            raise UnknownFamily(f"drive family {self.name!r}: its {part} ({target!r}) cannot "
                                f"be imported: {exc}") from None


def _builtin(name: str, controller: str, emulator: str, budget: str, *, fd: bool = False
             ) -> FamilyEntry:
    return FamilyEntry(name, f"firmware_py.drives.{name}.family:{controller}",
                       f"firmware_py.drives.{name}.config:CONFIG",
                       f"hil_bench.emulator.{name}.drives:{emulator}",
                       f"firmware_py.drives.{name}.panel:PANEL", budget, fd=fd)


#: The families that ship with the project.
BUILTIN: dict[str, FamilyEntry] = {e.name: e for e in (
    _builtin("sphere", "SphereDrives", "SphereEmulatedDrives",
             "can_protocol.budget:SCHEDULE"),
    _builtin("odrive", "ODriveDrives", "ODriveEmulatedDrives",
             "can_protocol.odrive_budget:SCHEDULE"),
    _builtin("moteus", "MoteusDrives", "MoteusEmulatedDrives",
             "can_protocol.moteus_budget:SCHEDULE", fd=True),
    _builtin("cubemars", "CubeMarsDrives", "CubeMarsEmulatedDrives",
             "can_protocol.cubemars_budget:SCHEDULE"),
)}

_registered: dict[str, FamilyEntry] = {}
_plugins: dict[str, FamilyEntry] | None = None


def _entry_points() -> dict[str, FamilyEntry]:
    global _plugins
    if _plugins is None:
        found: dict[str, FamilyEntry] = {}
        for ep in entry_points(group=ENTRY_POINT_GROUP):
            value = ep.load()
            if not isinstance(value, FamilyEntry):
                raise UnknownFamily(f"entry point {ep.name!r} of {ENTRY_POINT_GROUP}: "
                                    f"{ep.value} is not a FamilyEntry")
            found[ep.name] = value
        _plugins = found
    return _plugins


def _table() -> dict[str, FamilyEntry]:
    return {**BUILTIN, **_entry_points(), **_registered}


def names() -> list[str]:
    """Every known family name, sorted."""
    return sorted(_table())


def entry(name: str) -> FamilyEntry:
    """The entry of family ``name``; :class:`UnknownFamily` naming the known ones."""
    table = _table()
    if name not in table:
        raise UnknownFamily(f"{name!r} is not one of {sorted(table)}")
    return table[name]


def register(family: FamilyEntry) -> FamilyEntry:
    """Add ``family`` at run time (it shadows a built-in or entry-point one of its name)."""
    _registered[family.name] = family
    return family


def unregister(name: str) -> None:
    """Remove a family :func:`register` added (built-in and entry-point ones stay)."""
    _registered.pop(name, None)
