"""The emulator of a scenario's drive family: the native core, the ODrive or the moteus one."""

from __future__ import annotations

import dataclasses
from typing import Any

from firmware_py.config.typed import ConfigError
from hil_bench.emulator.core import EmulatorCore, receive_filters

__all__ = ["make_emulator", "emulator_receive_filters", "with_odrive_faults",
           "with_moteus_faults", "with_cubemars_faults"]


def make_emulator(scenario: Any, **kwargs: Any) -> EmulatorCore:
    """``EmulatorCore`` for ``[drives] kind = "sphere"`` (or none), ``ODriveEmulatorCore``
    for ``"odrive"``; keyword arguments are the cores'."""
    drives = getattr(scenario, "drives", None)
    if drives is not None and drives.kind == "odrive":
        from hil_bench.emulator.odrive.core import ODriveEmulatorCore
        return ODriveEmulatorCore(scenario, **kwargs)
    if drives is not None and drives.kind == "moteus":
        from hil_bench.emulator.moteus.core import MoteusEmulatorCore
        return MoteusEmulatorCore(scenario, **kwargs)
    if drives is not None and drives.kind == "cubemars":
        from hil_bench.emulator.cubemars.core import CubeMarsEmulatorCore
        return CubeMarsEmulatorCore(scenario, **kwargs)
    return EmulatorCore(scenario, **kwargs)


def emulator_receive_filters(scenario: Any, bus: Any) -> list[dict[str, int]]:
    """Kernel receive filters of the scenario's emulator."""
    drives = getattr(scenario, "drives", None)
    if drives is not None and drives.kind == "odrive":
        from hil_bench.emulator.odrive.core import odrive_receive_filters
        return odrive_receive_filters(scenario)
    if drives is not None and drives.kind == "moteus":
        from hil_bench.emulator.moteus.core import moteus_receive_filters
        return moteus_receive_filters(scenario)
    if drives is not None and drives.kind == "cubemars":
        from hil_bench.emulator.cubemars.core import cubemars_receive_filters
        return cubemars_receive_filters(scenario)
    return receive_filters(bus)


def _with_drive_faults(scenario: Any, faults: list[Any], kind: str, table: str,
                       default: Any, option: str, what: str) -> Any:
    """``scenario`` with ``faults`` added to its ``[<table>] faults`` (the emulator table of
    drive family ``kind``; ``default`` when the scenario has none)."""
    drives = getattr(scenario, "drives", None)
    if drives is None or drives.kind != kind:
        raise ConfigError(f"{option}: the scenario's drives are not {what} "
                          f"([drives] kind = \"{kind}\")")
    cfg = getattr(scenario, table, None) or default
    cfg = dataclasses.replace(cfg, faults=cfg.faults + tuple(faults))
    return dataclasses.replace(scenario, **{table: cfg})


def with_odrive_faults(scenario: Any, faults: list[Any]) -> Any:
    """``scenario`` with ``faults`` added to ``[odrive_emulator] faults``."""
    from hil_bench.emulator.odrive.config import ODriveEmulatorConfig
    return _with_drive_faults(scenario, faults, "odrive", "odrive_emulator",
                              ODriveEmulatorConfig(), "--odrive-fault", "ODrives")


def with_moteus_faults(scenario: Any, faults: list[Any]) -> Any:
    """``scenario`` with ``faults`` added to ``[moteus_emulator] faults``."""
    from hil_bench.emulator.moteus.config import MoteusEmulatorConfig
    return _with_drive_faults(scenario, faults, "moteus", "moteus_emulator",
                              MoteusEmulatorConfig(), "--moteus-fault", "moteus servos")


def with_cubemars_faults(scenario: Any, faults: list[Any]) -> Any:
    """``scenario`` with ``faults`` added to ``[cubemars_emulator] faults``."""
    from hil_bench.emulator.cubemars.config import CubeMarsEmulatorConfig
    return _with_drive_faults(scenario, faults, "cubemars", "cubemars_emulator",
                              CubeMarsEmulatorConfig(), "--cubemars-fault", "CubeMars drives")
