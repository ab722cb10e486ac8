"""The emulator of a scenario, its receive filters and its drive faults, for any family."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import can_protocol as cp
from can_protocol.secoc.contract import AUTH_FUNCTIONS
from can_protocol.secoc.node import auth_frame_id, contract_table, role_nodes
from firmware_py.config.typed import ConfigError
from hil_bench.emulator.core import EmulatorCore, drives_class
from hil_bench.emulator.drive_faults import DriveFault

__all__ = ["make_emulator", "emulator_receive_filters", "parse_drive_faults",
           "require_family", "with_drive_faults"]


def make_emulator(scenario: Any, **kwargs: Any) -> EmulatorCore:
    """The emulator of ``scenario`` (its drives those of its ``[drives]`` family);
    keyword arguments are :class:`EmulatorCore`'s."""
    return EmulatorCore(scenario, **kwargs)


def emulator_receive_filters(scenario: Any) -> list[dict[str, int]]:
    """Kernel receive filters of the scenario's emulator; on an authenticated bus with
    every frame of the controller's and its authentication frames (a stream
    authenticator's MAC is over all of its node's covered frames)."""
    filters = drives_class(scenario).receive_filters(scenario)
    auth = getattr(scenario, "auth", None)
    if auth is not None and auth.enabled:
        bus = getattr(scenario, "bus", None) or cp.BusConfig()
        node = role_nodes(bus)["Controller"]
        ids = [fid for fid, spec in contract_table(bus).items() if spec.sender == "Controller"]
        ids += [auth_frame_id(kind, node) for kind in AUTH_FUNCTIONS]
        filters = filters + [{"can_id": i, "can_mask": 0x7FF, "extended": False}
                             for i in sorted(set(ids))]
    return filters


def _family(scenario: Any) -> str:
    drives = getattr(scenario, "drives", None)
    return drives.kind if drives is not None else "sphere"


def require_family(scenario: Any, family: str, option: str) -> None:
    """A ConfigError naming ``option`` unless the scenario's drives are of ``family``."""
    if _family(scenario) != family:
        raise ConfigError(f"{option}: the scenario's drives are not {family} "
                          f"([drives] kind = \"{family}\")")


def parse_drive_faults(scenario: Any, specs: Sequence[str], option: str) -> list[DriveFault]:
    """``KIND:NODE[:START[:DURATION]]`` specs of the scenario's drive family's faults."""
    cls = drives_class(scenario)
    if cls.fault_type is None:
        raise ConfigError(f"{option}: the {_family(scenario)} drives have no drive faults to "
                          f"inject (--fault acts on their frames)")
    return [cls.fault_type.parse(s, option) for s in specs]


def with_drive_faults(scenario: Any, family: str, faults: Sequence[DriveFault],
                      option: str = "--drive-fault") -> Any:
    """``scenario`` with ``faults`` added to its ``[<family>_emulator] faults`` (the
    family's emulator table; its defaults when the scenario has none); a ConfigError
    unless the scenario's drives are of ``family``."""
    require_family(scenario, family, option)
    cls = drives_class(scenario)
    if cls.table is None or cls.config_type is None:
        raise ConfigError(f"{option}: the {family} drives have no drive faults to inject")
    cfg = getattr(scenario, cls.table, None) or cls.config_type()
    cfg = dataclasses.replace(cfg, faults=cfg.faults + tuple(faults))
    return scenario.with_drive_table(cls.table, cfg)
