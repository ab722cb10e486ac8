"""Ten minutes of every shipped ball-robot scenario, offline with the true state.

``simulate_scenario(sc, duration_s=600)`` on the scenario as shipped (20-120 s in its file):
the law and the reference it is evaluated against have no horizon (the circle in closed
form, firmware_py.control.circle; paths from their data). Robust quantities only: the run
completes finite with no fault, the tracking error over the last quarter and after the
start-up stays inside the scenario's bound, no slow wind-up of the FAT terms, and the
limits hold. Bounds: the issue's 1.5 cm rms for the circle demos, measured figures times
about two elsewhere (docs/ball-robot.md, "Ten minutes").
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from hil_bench.scenario import load_scenario, scenario_path
from hil_bench.sim import simulate_scenario

T = 600.0
# scenario: (rms_e_tail bound [m], max position error after 60 s [m])
BOUNDS = {
    "ball_robot": (0.015, 0.02),
    "hil_demo": (0.015, 0.03),
    "hil_localizer": (0.015, 0.03),
    "figure8": (0.015, 0.03),
    "waypoints": (0.01, 0.02),
    "radius_roll": (0.015, 0.03),
    "teleop": (0.01, 0.02),          # no setpoints offline: it holds its start on the slope
}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(BOUNDS))
def test_ten_minutes_true_state(name: str) -> None:
    sc = load_scenario(scenario_path(name))
    assert sc.law.kind == "ball_robot" and sc.scenario.duration_s < T
    res = simulate_scenario(sc, duration_s=T, record_hz=10.0)
    assert res.completed, res.reason
    assert res.duration_s == pytest.approx(T)
    assert np.all(np.isfinite(res.plant)) and np.all(np.isfinite(res.z))
    rms_bound, max_bound = BOUNDS[name]
    nd = res.diag[:, res.diag_names.index("norm_dhat")]
    late, early = nd[res.t >= 300.0], nd[(res.t >= 60.0) & (res.t < 300.0)]
    # the figures of docs/ball-robot.md §11 (pytest -s)
    print(json.dumps({"scenario": name, "rms_e_tail_m": res.metrics()["rms_e_tail"],
                      "max_after_60s_m": float(res.pos_err[res.t >= 60.0].max()),
                      "max_3_60s_m": float(res.pos_err[(res.t >= 3.0) & (res.t < 60.0)].max()),
                      "max_abs_tau": res.max_abs_tau, "norm_dhat_early_late":
                      [float(early.max()), float(late.max())]}))
    assert res.metrics()["rms_e_tail"] <= rms_bound
    assert res.pos_err[res.t >= 60.0].max() <= max_bound
    assert late.max() <= 1.2 * early.max() + 1e-9         # no slow wind-up
    assert res.max_abs_tau <= sc.law.limits.tau_max + 1e-12
    q = res.meas[:, 8:10]
    assert np.abs(q).max() <= sc.law.gains.q_max


def test_the_odrive_demo_is_the_demo_offline() -> None:
    """hil_demo_odrive differs from hil_demo in its drives only, which the offline simulation
    does not model: the 600 s run of hil_demo stands for both."""
    a, b = load_scenario(scenario_path("hil_demo")), load_scenario(scenario_path("hil_demo_odrive"))
    for f in ("model", "plant", "reference", "law", "initial", "sim"):
        assert getattr(a, f) == getattr(b, f), f
    assert dataclasses.replace(a.scenario, name="x", description="") == \
        dataclasses.replace(b.scenario, name="x", description="")
