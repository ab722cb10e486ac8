"""Offline closed loop (hil_bench.sim): modes, guard, and the MODEL.md facts it reproduces."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from firmware_py.control.basis import BasisConfig
from firmware_py.model.params import HoopParams
from hil_bench.scenario import load_scenario
from hil_bench.sim import simulate_scenario

SCEN = Path(__file__).parents[2] / "hil_bench" / "scenarios"


def _hoop(name: str = "hoop"):
    return load_scenario(SCEN / f"{name}.toml")


def _window_max(res, lo: float, hi: float) -> float:
    m = (res.t >= lo) & (res.t <= hi)
    return float(np.max(res.pos_err[m]))


def test_sampled_and_continuous_agree_for_the_nonadaptive_law() -> None:
    sc = _hoop("hoop_sampled")
    a = simulate_scenario(sc, adaptive=False, duration_s=3.0, control_hz=1000.0)
    b = simulate_scenario(sc, adaptive=False, duration_s=3.0, mode="continuous",
                          continuous_hz=4000.0)
    ia = np.searchsorted(a.t, [1.0, 2.0, 3.0])
    ib = np.searchsorted(b.t, [1.0, 2.0, 3.0])
    np.testing.assert_allclose(a.meas[ia, 0], b.meas[ib, 0], atol=2e-3)


def test_result_is_a_data_object_with_metrics() -> None:
    res = simulate_scenario(_hoop("hoop_sampled"), adaptive=True, duration_s=1.0)
    n = res.t.size
    assert res.meas.shape == (n, 5) and res.tau.shape == (n, 1) and res.z.shape == (n, 3)
    assert res.diag.shape == (n, len(res.diag_names)) and res.completed
    m = res.metrics()
    assert set(m) == {"duration_s", "max_abs_e_tail", "rms_e_tail", "max_abs_tau",
                      "completed", "reason"}
    assert m["rms_e_tail"] <= m["max_abs_e_tail"] and abs(m["duration_s"] - 1.0) < 1e-9


def test_point_mass_pendulum_hits_the_singularity_near_0_18_s() -> None:
    """MODEL.md §1: with Jp = mp l^2 the gain H crosses zero; the run stops near t = 0.18 s."""
    sc = _hoop()
    pm = dataclasses.replace(sc, model=dataclasses.replace(sc.model, Jp_extra=0.0),
                             plant=dataclasses.replace(sc.plant, params=dataclasses.replace(
                                 sc.plant.params, Jp_extra=0.0)))
    for adaptive in (True, False):
        res = simulate_scenario(pm, adaptive=adaptive, duration_s=1.0, continuous_hz=10000.0)
        assert not res.completed
        assert 0.12 < res.duration_s < 0.25, res.reason
        assert np.all(np.isfinite(res.plant)) and np.all(np.isfinite(res.tau))


def test_guard_stops_a_diverging_run_before_any_nan() -> None:
    sc = _hoop("hoop_sampled")
    res = simulate_scenario(sc, adaptive=True, control_hz=200.0)
    assert not res.completed and "diverged" in res.reason
    for arr in (res.plant, res.meas, res.tau, res.z, res.diag, res.e):
        assert np.all(np.isfinite(arr))
    assert res.duration_s < sc.scenario.duration_s


@pytest.mark.slow
def test_hoop_continuous_reproduces_the_paper_claim() -> None:
    """MODEL.md §1: max|e| over [15, 20] ~8e-5 m adaptive vs ~7.4e-3 m non-adaptive."""
    sc = _hoop()
    # 5 kHz instead of the scenario's 10 kHz: the same numbers to 3 digits, half the time
    a = simulate_scenario(sc, adaptive=True, continuous_hz=5000.0)
    n = simulate_scenario(sc, adaptive=False, continuous_hz=5000.0)
    assert a.completed and n.completed
    ea, en = _window_max(a, 15.0, 20.0), _window_max(n, 15.0, 20.0)
    assert ea <= 2e-4 and en / ea >= 20.0
    assert 4e-5 < ea < 1.6e-4 and 6e-3 < en < 9e-3
    assert _window_max(a, 19.0, 20.0) < 4e-5
    assert 4e-3 < _window_max(a, 5.0, 10.0) < 8e-3      # barely better than non-adaptive early
    assert 60.0 < np.degrees(np.max(np.abs(a.meas[:, 2]))) < 90.0   # the pendulum swings


@pytest.mark.slow
def test_sampled_adaptive_law_diverges_and_nonadaptive_stays_bounded() -> None:
    """MODEL.md §1: at 500 Hz the adaptive law leaves the band after ~11 s and blows up by
    ~13.8 s (the guard stops it first); the non-adaptive law stays near 7.5e-3 m."""
    sc = _hoop("hoop_sampled")
    a = simulate_scenario(sc, adaptive=True)
    assert not a.completed and 11.0 < a.duration_s < 13.8
    first_cm = a.t[np.argmax(a.pos_err > 0.01)]
    assert 10.5 < first_cm < 12.0
    for hz in (200.0, 500.0, 1000.0):
        n = simulate_scenario(sc, adaptive=False, control_hz=hz)
        assert n.completed and n.metrics()["max_abs_e_tail"] < 9e-3
    loose = simulate_scenario(sc, adaptive=True, guard_rate_max=1e4, guard_e_max=1e3,
                              guard_tau_max=1e9)
    # MODEL.md: "at 500 Hz after 13.8 s". How long the blow-up takes once the divergence
    # has begun depends on the last bits: 13.79 s here, 14.14 s and 14.13 s with e(0) =
    # +-1e-13 m (the guarded stop and the first cm above do not move), so only the order
    # and a loose bound are pinned (docs/ball-paper-study.md 4b).
    assert not loose.completed and a.duration_s < loose.duration_s < 16.0
    for arr in (loose.plant, loose.tau, loose.z):
        assert np.all(np.isfinite(arr))


@pytest.mark.slow
def test_ball_paper_scenario_diverges_within_seconds() -> None:
    """MODEL.md §2: the paper's ball scenario diverges (adaptive first) within seconds. The
    exact times move with the integration step (10/20/40 kHz: 2.4-2.7 s adaptive, 3.7-5.5 s
    non-adaptive), so only the ordering and a loose bound are pinned."""
    sc = load_scenario(SCEN / "ball_paper.toml")
    a = simulate_scenario(sc, adaptive=True, duration_s=6.0)
    n = simulate_scenario(sc, adaptive=False, duration_s=6.0)
    assert not a.completed and not n.completed
    assert a.duration_s < n.duration_s < 6.0
    assert np.all(np.isfinite(a.plant)) and np.all(np.isfinite(n.tau))


def test_clipped_time_base_keeps_the_sampled_law_stable() -> None:
    """MODEL.md §1: clipping the time base at 8 s keeps it stable at 500 Hz (tail ~2.7e-3 m)."""
    sc = _hoop("hoop_sampled")
    clipped = dataclasses.replace(sc, law=dataclasses.replace(
        sc.law, basis=BasisConfig("polynomial", 2, time_clip_s=8.0)))
    res = simulate_scenario(clipped, adaptive=True)
    assert res.completed
    assert 2.0e-3 < res.metrics()["max_abs_e_tail"] < 3.4e-3


def test_hoop_params_point_mass_gain_sign() -> None:
    p = HoopParams(m=0.5, mp=1.0, R=0.2, l=0.15)
    assert p.Jp < p.mp * p.R * p.l  # why the point-mass case is singular
