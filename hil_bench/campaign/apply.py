"""A draw applied to the base scenario: the scenario (and faults) of one run.

Plain keys set one value of the base scenario's TOML tables
(:mod:`hil_bench.campaign.keys`). Derived keys: ``floor.slope_deg`` /
``floor.slope_dir_deg`` set the shell's external torque of a floor slope (the downhill force
``F = (m + mp) g sin(slope) (cos dir, sin dir)`` at the centre, ``tau = R (-F_y, F_x, 0)``
about the contact, with the drawn true masses and radius); ``fault`` injects one emulator
fault over the ``[faults]`` window (HIL only: offline there is no bus to fault). In HIL
mode the estimator's rolling-radius scale is set to the true radius over the design one:
the robot's radius is calibrated before it is signed off (docs/estimation.md).
"""

from __future__ import annotations

import copy
import math
import tomllib
from typing import Any

from hil_bench.campaign.keys import DERIVED_KEYS, NO_FAULT, set_key
from hil_bench.campaign.spec import CampaignSpec
from hil_bench.emulator.config import FaultEvent, FaultsConfig
from hil_bench.scenario import Scenario, scenario_from_mapping

__all__ = ["base_mapping", "scenario_for", "faults_for"]

def base_mapping(spec: CampaignSpec) -> dict[str, Any]:
    """The base scenario's tables as parsed (a fresh copy)."""
    return tomllib.loads(spec.base_text)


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
        if key in applies and key not in DERIVED_KEYS:
            set_key(raw, key, value)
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
