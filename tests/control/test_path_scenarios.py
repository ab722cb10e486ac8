"""Closed-loop runs of the path scenarios (hil_bench/scenarios/{figure8,waypoints}.toml),
offline with the true state: the figures docs/ball-robot.md §10 states."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hil_bench.scenario import load_scenario
from hil_bench.sim import build_law, simulate_scenario

SCEN = Path(__file__).parents[2] / "hil_bench" / "scenarios"


def _check_limits(sc, res) -> None:
    lim, gains = sc.law.limits, sc.law.gains
    assert res.completed, res.reason
    assert res.max_abs_tau <= lim.tau_max + 1e-12
    q = res.meas[:, 8:10]
    assert np.abs(q).max() <= gains.q_max                       # travel
    assert np.arccos(np.cos(q[:, 0]) * np.cos(q[:, 1])).max() <= gains.tilt_max


@pytest.mark.slow
def test_figure_eight_tracks_within_a_centimetre():
    sc = load_scenario(SCEN / "figure8.toml")
    res = simulate_scenario(sc)
    _check_limits(sc, res)
    assert res.duration_s == pytest.approx(120.0)
    assert res.metrics()["rms_e_tail"] <= 0.01


@pytest.mark.slow
def test_waypoints_are_passed_and_the_end_is_held():
    sc = load_scenario(SCEN / "waypoints.toml")
    res = simulate_scenario(sc)
    _check_limits(sc, res)
    ref = build_law(sc).reference
    pts = np.array(ref.waypoints)
    assert len(pts) >= 9
    p = res.plant[:, 0:2]
    for x, y in pts:
        assert np.min(np.hypot(p[:, 0] - x, p[:, 1] - y)) <= 0.03
    held = res.t >= ref.t_end + 5.0
    assert held.sum() > 100
    assert np.max(np.hypot(p[held, 0] - pts[-1, 0], p[held, 1] - pts[-1, 1])) <= 0.02
