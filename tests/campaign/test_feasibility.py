"""The per-draw feasibility figure (hil_bench.campaign.feasibility): what the linear,
worst-phase estimate needs against the tilt limit, the drives and the friction."""

from __future__ import annotations

import dataclasses
import math

import pytest

from hil_bench.campaign.feasibility import FEASIBILITY_KEYS, feasibility
from hil_bench.scenario import load_scenario, scenario_path


@pytest.fixture(scope="module")
def demo():
    return load_scenario(scenario_path("hil_demo"))


def _with(sc, reference: dict | None = None, **effects):
    fx = dataclasses.replace(sc.plant.effects, **effects)
    out = dataclasses.replace(sc, plant=dataclasses.replace(sc.plant, effects=fx))
    if reference is not None:
        out = dataclasses.replace(out, reference=dataclasses.replace(sc.reference, **reference))
    return out


def _quiet(sc, **effects):
    """No disturbance, no rolling resistance, the robot at rest: only what is given."""
    base = {"dist_axis": (), "dist_amp": (), "dist_freq": (), "dist_phase": (),
            "rolling_coulomb": 0.0, "rolling_viscous": 0.0, "external_torque": ()}
    base.update(effects)
    return _with(sc, reference={"omega_amp": 0.0}, **base)


def test_the_demo_draw_is_well_inside_its_authority(demo) -> None:
    f = feasibility(demo)
    assert set(f) == set(FEASIBILITY_KEYS)
    assert f["feasible"] and f["authority"] < 0.3
    assert f["tilt_max"] == 0.6 and f["tau_max"] == 2.0


def test_a_slope_alone_needs_the_static_tilt(demo) -> None:
    p = demo.plant.params
    torque = 0.3
    f = feasibility(_quiet(demo, external_torque=(torque, 0.0, 0.0)))
    assert f["tilt_need"] == pytest.approx(math.asin(torque / (p.mp * p.g * p.l)), rel=1e-12)
    assert f["tau_need"] == pytest.approx(torque, rel=1e-12)
    # steeper than the pendulum's static authority mp g l sin(tilt_max): no law can hold it
    steep = p.mp * p.g * p.l * math.sin(0.6) * 1.01
    f = feasibility(_quiet(demo, external_torque=(0.0, steep, 0.0)))
    assert not f["feasible"] and f["authority"] == pytest.approx(f["tilt_need"] / 0.6)


def test_a_disturbance_counts_only_beyond_what_the_spec_leaves(demo) -> None:
    p = demo.plant.params
    w = 2.0
    allow = w * w * math.sqrt(2.0) * 0.02 / p.R
    below = feasibility(_quiet(demo, dist_axis=(0,), dist_amp=(0.9 * allow,), dist_freq=(w,),
                               dist_phase=(0.0,)))
    assert below["tilt_need"] == 0.0 and below["tau_need"] == 0.0
    one = feasibility(_quiet(demo, dist_axis=(0,), dist_amp=(allow + 1.0,), dist_freq=(w,),
                             dist_phase=(0.0,)))
    two = feasibility(_quiet(demo, dist_axis=(0,), dist_amp=(allow + 2.0,), dist_freq=(w,),
                             dist_phase=(0.0,)))
    assert two["tilt_need"] == pytest.approx(2.0 * one["tilt_need"], rel=1e-12)
    # two axes at the worst phase add as a vector
    both = feasibility(_quiet(demo, dist_axis=(0, 1), dist_amp=(allow + 1.0, allow + 1.0),
                              dist_freq=(w, w), dist_phase=(0.0, 0.0)))
    assert both["tilt_need"] == pytest.approx(math.sqrt(2.0) * one["tilt_need"], rel=1e-12)


def test_at_the_pendulums_transmission_zero_nothing_can_cancel(demo) -> None:
    p = demo.plant.params
    jp = p.Jpc + p.mp * p.l ** 2
    w0 = math.sqrt(p.mp * p.g * p.l / (jp - p.mp * p.R * p.l))
    f = feasibility(_quiet(demo, dist_axis=(1,), dist_amp=(50.0,), dist_freq=(w0,),
                           dist_phase=(0.0,)))
    assert not f["feasible"] and math.isinf(f["tilt_need"])


def test_the_drive_limit_and_the_friction_bind(demo) -> None:
    sc = _quiet(demo, external_torque=(0.3, 0.0, 0.0))
    law = dataclasses.replace(sc.law, limits=dataclasses.replace(sc.law.limits, tau_max=0.2))
    f = feasibility(dataclasses.replace(sc, law=law))
    assert not f["feasible"] and f["authority"] == pytest.approx(0.3 / 0.2)
    p = sc.plant.params
    sin_slope = 0.3 / ((p.m + p.mp) * p.g * p.R)
    mu = 0.5 * sin_slope
    f = feasibility(_quiet(demo, external_torque=(0.3, 0.0, 0.0), friction_mu=mu))
    assert f["friction_ratio"] == pytest.approx(sin_slope / (mu * math.sqrt(1 - sin_slope**2)))
    assert not f["feasible"]


STEEP = """
[campaign]
name = "steep"
base = "hil_demo"
draws = 4
design = "lhs"
seed = 3
duration_s = 1.0

[criteria]
rms_e_tail_max = 0.02

[[inputs]]
key = "floor.slope_deg"
low = {low}
high = {high}
"""


def _rows(draws: int, adaptive_pass: list[bool]) -> list[dict]:
    rows = []
    for d in range(draws):
        rows.append({"index": 2 * d, "draw": d, "law": "adaptive", "passed": adaptive_pass[d]})
        rows.append({"index": 2 * d + 1, "draw": d, "law": "nonadaptive", "passed": False})
    return rows


def test_campaign_summary_counts_the_excluded_draws_apart(tmp_path) -> None:
    from hil_bench.campaign.feasibility import summarize_feasibility
    from hil_bench.campaign.report import _feasibility_md
    from hil_bench.campaign.spec import spec_from_text

    mild = spec_from_text(STEEP.format(low=0.0, high=1.0), tmp_path)
    f = summarize_feasibility(mild, _rows(4, [True, True, False, True]))
    assert f["draws"] == 4 and f["excluded"] == []
    assert f["laws"]["adaptive"]["passed"] == 3 and f["laws"]["adaptive"]["n"] == 4
    # 25-30 deg: the slope alone needs more than the pendulum's static authority
    steep = spec_from_text(STEEP.format(low=25.0, high=30.0), tmp_path)
    f = summarize_feasibility(steep, _rows(4, [False] * 4))
    assert len(f["excluded"]) == 4 and {x["binds"] for x in f["excluded"]} == {"tilt"}
    assert f["laws"]["adaptive"]["n"] == 0
    text = "\n".join(_feasibility_md(f))
    assert "4 of 4 draws need more tilt" in text and "| 0 |" in text


def test_the_wide_spec_loads_over_the_envelope() -> None:
    from hil_bench.campaign.spec import load_spec

    spec = load_spec("wide")
    by_key = {i.key: i for i in spec.inputs}
    assert spec.campaign.draws >= 500 and spec.campaign.laws == (
        "adaptive", "nonadaptive", "integral", "adaptive_integral", "adaptive_integral_learnt")
    assert (by_key["plant.params.m"].low, by_key["plant.params.m"].high) == (0.35, 0.65)
    assert (by_key["plant.params.mp"].low, by_key["plant.params.mp"].high) == (0.7, 1.3)
    assert by_key["plant.params.l"].low == 0.11 and by_key["plant.params.l"].high < 0.188
    assert (by_key["plant.params.R"].low, by_key["plant.params.R"].high) == (0.188, 0.212)
    assert by_key["floor.slope_deg"].high == 4.0
    assert by_key["plant.effects.dist_amp[0]"].high == 1.5
    assert by_key["plant.effects.dist_freq[1]"].low == pytest.approx(2 * math.pi * 0.3, 1e-3)
    assert by_key["plant.effects.dist_freq[1]"].high == pytest.approx(2 * math.pi * 4.0, 1e-3)
    assert (by_key["plant.effects.friction_mu"].low,
            by_key["plant.effects.friction_mu"].high) == (0.25, 0.8)
