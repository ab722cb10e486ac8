"""Motor-drive families: how the controller talks to its two joint drives.

A family is one folder, ``firmware_py/drives/<name>/``: ``family.py`` (the class behind
:class:`~firmware_py.drives.base.DriveFamily`, which the controller core calls at fixed
points and knows nothing else of), ``config.py`` (its ``[drives]`` schema) and
``panel.py`` (the console's drive panel). Its emulated drives are the bench's
``hil_bench/emulator/<name>/``. The registry :mod:`can_protocol.families` names all of
them, lazily, by family name: a new family is its folders and one entry (in
:data:`can_protocol.families.BUILTIN`, an entry point, or
:func:`can_protocol.families.register`), not a change to the core (docs/drives.md,
"Adding a drive family").

``[drives] kind`` picks the family (:func:`firmware_py.config.drives.build_drives`).
"""

from __future__ import annotations

from typing import Any

from can_protocol import families
from firmware_py.config.drives import DrivesConfig
from firmware_py.config.typed import ConfigError
from firmware_py.drives.base import DriveFamily, DriveHost

__all__ = ["family_class", "make_drives"]


def family_class(kind: str) -> type[DriveFamily]:
    """The controller-side class of family ``kind`` (imported now); an unknown name or a
    family that cannot be imported is a ConfigError naming ``drives.kind``."""
    try:
        return families.entry(kind).load("controller")
    except families.UnknownFamily as exc:
        raise ConfigError(f"drives.kind: {exc}") from None


def make_drives(config: Any, host: DriveHost) -> DriveFamily:
    """The drive family of ``config.drives`` (``sphere`` when absent) bound to ``host``
    (the controller core)."""
    drives = getattr(config, "drives", None) or DrivesConfig()
    return family_class(drives.kind)(drives, config, host)
