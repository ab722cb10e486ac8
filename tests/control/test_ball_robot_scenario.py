"""Closed-loop runs of the realistic ball scenario (hil_bench/scenarios/ball_robot.toml)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hil_bench.scenario import load_scenario
from hil_bench.sim import simulate_scenario

SCENARIO = Path(__file__).parents[2] / "hil_bench" / "scenarios" / "ball_robot.toml"
E_TAIL_MAX = 0.05          # m, rms position error over the last quarter (ball_robot's goal)


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(SCENARIO)


def _check_limits(scenario, res) -> None:
    lim, gains = scenario.law.limits, scenario.law.gains
    assert res.max_abs_tau <= lim.tau_max + 1e-12
    # slew limit between recorded samples (they may be several control periods apart)
    dtau = np.abs(np.diff(res.tau, axis=0))
    gap = np.diff(res.t)[:, None]
    assert np.all(dtau <= lim.tau_rate_max * (gap + 1e-9) + 1e-9)
    q = res.meas[:, 8:10]
    assert np.abs(q).max() <= gains.q_max            # pendulum travel
    tilt = np.arccos(np.cos(q[:, 0]) * np.cos(q[:, 1]))
    assert tilt.max() <= gains.q_max
    bounds = {"ahat": gains.bound_pos, "dhat": scenario.law.adaptation.bound}
    for name, sl in res.adapt_slices.items():
        theta = res.z[:, sl].reshape(res.z.shape[0], -1, 2)
        assert np.all(np.linalg.norm(theta, axis=2) <= bounds[name] + 1e-9)


def _pair(scenario, duration_s):
    ad = simulate_scenario(scenario, adaptive=True, duration_s=duration_s)
    na = simulate_scenario(scenario, adaptive=False, duration_s=duration_s)
    return ad, na


def test_short_realistic_run_tracks_within_limits(scenario):
    ad, na = _pair(scenario, 20.0)
    assert ad.completed, ad.reason
    assert na.completed, na.reason
    m_ad, m_na = ad.metrics(), na.metrics()
    assert m_ad["rms_e_tail"] <= E_TAIL_MAX
    assert m_ad["rms_e_tail"] < 0.5 * m_na["rms_e_tail"]
    _check_limits(scenario, ad)
    _check_limits(scenario, na)


@pytest.mark.slow
def test_full_realistic_run_meets_the_bound(scenario):
    assert scenario.scenario.duration_s >= 60.0
    ad, na = _pair(scenario, None)
    assert ad.completed and na.completed
    assert ad.duration_s >= 60.0 - 1e-9
    m_ad, m_na = ad.metrics(), na.metrics()
    assert m_ad["rms_e_tail"] <= E_TAIL_MAX
    assert m_ad["rms_e_tail"] < m_na["rms_e_tail"]
    _check_limits(scenario, ad)


@pytest.mark.slow
def test_long_run_stays_bounded(scenario):
    """Ten minutes at 500 Hz: the bounded basis and drift protection keep the FAT terms put."""
    # the scenario as shipped (60 s): the reference has no horizon (firmware_py.control.circle)
    res = simulate_scenario(scenario, adaptive=True, duration_s=600.0, record_hz=10.0)
    assert res.completed, res.reason
    assert res.metrics()["rms_e_tail"] <= E_TAIL_MAX
    nd = res.diag[:, res.diag_names.index("norm_dhat")]
    late, early = nd[res.t >= 300.0], nd[(res.t >= 60.0) & (res.t < 300.0)]
    assert late.max() <= 1.2 * early.max()           # no slow wind-up
    _check_limits(scenario, res)
