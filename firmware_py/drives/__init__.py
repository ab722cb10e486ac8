"""Motor-drive families: how the controller talks to its two joint drives.

A family is a class behind the small interface :class:`~firmware_py.drives.base.DriveFamily`;
the controller core calls it at fixed points (a frame of the family's own framing
arrives, a period's torques go out, arm/disarm/E-stop, supervision) and knows nothing
else of it. Families are registered by name as ``"module:Class"`` strings and imported
only when chosen, the way python-can registers its interfaces, so a new family (moteus)
is a new module and one line in :data:`FAMILIES`, not a change to the core. A third
party can also register one at run time with :func:`register`.

``[drives] kind`` picks the family (``firmware_py.config.drives.DrivesConfig``).
"""

from __future__ import annotations

import importlib
from typing import Any

from firmware_py.config.drives import DrivesConfig
from firmware_py.config.typed import ConfigError

__all__ = ["FAMILIES", "register", "family_class", "make_drives"]

#: Family name -> ``"module:Class"`` (imported lazily).
FAMILIES: dict[str, str] = {
    "sphere": "firmware_py.drives.sphere:SphereDrives",
    "odrive": "firmware_py.drives.odrive:ODriveDrives",
    "moteus": "firmware_py.drives.moteus:MoteusDrives",
    "cubemars": "firmware_py.drives.cubemars.family:CubeMarsDrives",
}


def register(name: str, target: str) -> None:
    """Register a drive family ``name`` implemented by ``"module:Class"``."""
    if ":" not in target:
        raise ValueError(f"drive family {name!r}: expected 'module:Class', got {target!r}")
    FAMILIES[name] = target


def family_class(kind: str) -> type:
    """The class of family ``kind`` (imported now); unknown names are a ConfigError."""
    if kind not in FAMILIES:
        raise ConfigError(f"drives.kind: {kind!r} is not one of {sorted(FAMILIES)}")
    module_name, _, cls_name = FAMILIES[kind].partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ConfigError(f"drives.kind: family {kind!r} cannot be imported "
                          f"({module_name}): {exc}") from None
    return getattr(module, cls_name)


def make_drives(config: Any, host: Any) -> Any:
    """The drive family of ``config.drives`` (``sphere`` when absent) bound to ``host``
    (the controller core)."""
    drives = getattr(config, "drives", None) or DrivesConfig()
    return family_class(drives.kind)(drives, config, host)
