"""A draw applied to the base scenario: the scenario (and faults) of one run.

Plain keys set one value of the base scenario's TOML tables (``plant.params.mp``,
``initial.q[0]``). Derived keys: ``floor.slope_deg`` / ``floor.slope_dir_deg`` set the
shell's external torque of a floor slope (the downhill force
``F = (m + mp) g sin(slope) (cos dir, sin dir)`` at the centre, ``tau = R (-F_y, F_x, 0)``
about the contact, with the drawn true masses and radius); ``fault`` injects one emulator
fault over the ``[faults]`` window (HIL only: offline there is no bus to fault). In HIL
mode the estimator's rolling-radius scale is set to the true radius over the design one:
the robot's radius is calibrated before it is signed off (docs/estimation.md).
"""

from __future__ import annotations

import copy
import math
import re
import tomllib
from typing import Any

from firmware_py.config.typed import ConfigError
from hil_bench.campaign.spec import NO_FAULT, CampaignSpec
from hil_bench.emulator.config import FaultEvent, FaultsConfig
from hil_bench.scenario import Scenario, scenario_from_mapping

__all__ = ["base_mapping", "check_key", "scenario_for", "faults_for"]

_INDEX = re.compile(r"^(.*)\[(\d+)\]$")


def base_mapping(spec: CampaignSpec) -> dict[str, Any]:
    """The base scenario's tables as parsed (a fresh copy)."""
    return tomllib.loads(spec.base_text)


def _locate(raw: dict[str, Any], key: str) -> tuple[dict[str, Any], str, int | None]:
    """(table, leaf, index) of ``key`` in ``raw``, creating tables the base leaves out (the
    scenario's own validation then judges the key)."""
    m = _INDEX.match(key)
    path, index = (m.group(1), int(m.group(2))) if m else (key, None)
    *tables, leaf = path.split(".")
    target = raw
    for t in tables:
        nxt = target.setdefault(t, {})
        if not isinstance(nxt, dict):
            raise ConfigError(f"{key!r}: {t} is not a table in the base scenario")
        target = nxt
    return target, leaf, index


def check_key(raw: dict[str, Any], key: str, value: float | str) -> None:
    """Raise :class:`ConfigError` unless setting ``key`` to ``value`` gives a valid scenario
    (an element ``[i]`` must exist in the base; a plain key may be one it leaves out)."""
    raw = copy.deepcopy(raw)
    target, leaf, index = _locate(raw, key)
    if index is not None:
        current = target.get(leaf)
        if not isinstance(current, list) or index >= len(current):
            raise ConfigError(f"{key!r}: the base scenario's {leaf} has no element {index}")
    _set(raw, key, value)
    scenario_from_mapping(raw)


def _set(raw: dict[str, Any], key: str, value: float | str) -> None:
    target, leaf, index = _locate(raw, key)
    value = value if isinstance(value, str) else float(value)
    if index is None:
        target[leaf] = value
    else:
        target[leaf] = list(target[leaf])
        target[leaf][index] = value


def _slope_torque(raw: dict[str, Any], slope_deg: float, dir_deg: float) -> list[float]:
    p = raw["plant"]["params"]
    force = (p["m"] + p["mp"]) * p["g"] * math.sin(math.radians(slope_deg))
    fx, fy = force * math.cos(math.radians(dir_deg)), force * math.sin(math.radians(dir_deg))
    return [-p["R"] * fy, p["R"] * fx, 0.0]


def scenario_for(spec: CampaignSpec, values: dict[str, Any], mode: str) -> Scenario:
    """The scenario of a draw with input ``values`` in ``mode``."""
    raw = copy.deepcopy(base_mapping(spec))
    applies = {i.key for i in spec.inputs if mode in i.modes}
    for key, value in values.items():
        if key in applies and key not in ("floor.slope_deg", "floor.slope_dir_deg", "fault"):
            _set(raw, key, value)
    if "floor.slope_deg" in applies:
        dir_deg = values.get("floor.slope_dir_deg", 0.0)
        effects = raw["plant"].setdefault("effects", {})
        effects["external_torque"] = _slope_torque(raw, values["floor.slope_deg"], dir_deg)
    if spec.campaign.duration_s is not None:
        raw["scenario"]["duration_s"] = spec.campaign.duration_s
    if mode == "hil" and "estimator" in raw:
        raw["estimator"]["rolling_radius_scale"] = (raw["plant"]["params"]["R"]
                                                    / raw["model"]["R"])
    return scenario_from_mapping(raw, spec.base_path.parent)


def faults_for(spec: CampaignSpec, values: dict[str, Any], seed: int) -> FaultsConfig | None:
    """The injected fault of a draw (HIL), None when it has none."""
    kind = values.get("fault", NO_FAULT)
    if kind == NO_FAULT or not any(i.key == "fault" and "hil" in i.modes for i in spec.inputs):
        return None
    w = spec.faults
    event = FaultEvent(kind=kind, target=w.target, start_s=w.start_s,
                       duration_s=w.duration_s, fraction=w.fraction, delay_s=w.delay_s)
    return FaultsConfig(events=(event,), seed=seed)
