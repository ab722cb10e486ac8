"""The emulator of a scenario's drive family: the native core, or the ODrive one."""

from __future__ import annotations

from typing import Any

from hil_bench.emulator.core import EmulatorCore, receive_filters

__all__ = ["make_emulator", "emulator_receive_filters"]


def make_emulator(scenario: Any, **kwargs: Any) -> EmulatorCore:
    """``EmulatorCore`` for ``[drives] kind = "sphere"`` (or none), ``ODriveEmulatorCore``
    for ``"odrive"``; keyword arguments are the cores'."""
    drives = getattr(scenario, "drives", None)
    if drives is not None and drives.kind == "odrive":
        from hil_bench.emulator.odrive.core import ODriveEmulatorCore
        return ODriveEmulatorCore(scenario, **kwargs)
    return EmulatorCore(scenario, **kwargs)


def emulator_receive_filters(scenario: Any, bus: Any) -> list[dict[str, int]]:
    """Kernel receive filters of the scenario's emulator."""
    drives = getattr(scenario, "drives", None)
    if drives is not None and drives.kind == "odrive":
        from hil_bench.emulator.odrive.core import odrive_receive_filters
        return odrive_receive_filters(scenario)
    return receive_filters(bus)
