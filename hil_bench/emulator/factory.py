"""The emulator of a scenario's drive family: the native core, the ODrive or the moteus one."""

from __future__ import annotations

import dataclasses
from typing import Any

from firmware_py.config.typed import ConfigError
from hil_bench.emulator.core import EmulatorCore, receive_filters

__all__ = ["make_emulator", "emulator_receive_filters", "with_odrive_faults",
           "with_moteus_faults"]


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
    return receive_filters(bus)


def with_odrive_faults(scenario: Any, faults: list[Any]) -> Any:
    """``scenario`` with ``faults`` added to ``[odrive_emulator] faults``."""
    drives = getattr(scenario, "drives", None)
    if drives is None or drives.kind != "odrive":
        raise ConfigError("--odrive-fault: the scenario's drives are not ODrives "
                          "([drives] kind = \"odrive\")")
    from hil_bench.emulator.odrive.config import ODriveEmulatorConfig
    cfg = getattr(scenario, "odrive_emulator", None) or ODriveEmulatorConfig()
    cfg = dataclasses.replace(cfg, faults=cfg.faults + tuple(faults))
    return dataclasses.replace(scenario, odrive_emulator=cfg)


def with_moteus_faults(scenario: Any, faults: list[Any]) -> Any:
    """``scenario`` with ``faults`` added to ``[moteus_emulator] faults``."""
    drives = getattr(scenario, "drives", None)
    if drives is None or drives.kind != "moteus":
        raise ConfigError("--moteus-fault: the scenario's drives are not moteus servos "
                          "([drives] kind = \"moteus\")")
    from hil_bench.emulator.moteus.config import MoteusEmulatorConfig
    cfg = getattr(scenario, "moteus_emulator", None) or MoteusEmulatorConfig()
    cfg = dataclasses.replace(cfg, faults=cfg.faults + tuple(faults))
    return dataclasses.replace(scenario, moteus_emulator=cfg)
