"""Controller and emulator closed loop over python-can's virtual bus, in lock-step."""

from __future__ import annotations

import numpy as np
import pytest

from hil_bench.hil.run import run_hil, torque_frames
from hil_bench.hil.setup import scenario_with
from hil_bench.sim import simulate_scenario


def _match_scenario():
    # what differs between the HIL loop and the offline simulation by design is removed:
    # the controller dead-reckons with its calibrated radius (the sim measures the true
    # position): the plant gets the model's radius and the estimator no calibration; the
    # drives' lag is not in the sim. Every other mismatch (masses, lengths, inertia, slope,
    # friction, bumps) stays.
    return scenario_with({"plant.params": {"R": 0.2}, "motors": {"lag_s": 0.0},
                          "estimator": {"rolling_radius_scale": 1.0}})


def test_noise_free_hil_matches_offline_simulation() -> None:
    scenario = _match_scenario()
    duration = 6.0
    hil = run_hil(scenario, duration_s=duration, noise=False)
    sim = simulate_scenario(scenario, duration_s=duration)
    assert sim.completed and hil.final_state == "running"
    idx = np.searchsorted(hil.t, sim.t - 1e-9)
    assert np.max(np.abs(hil.t[idx] - sim.t)) < 1e-9        # same instants
    dev = np.hypot(hil.y[idx, 0] - sim.plant[:, 0], hil.y[idx, 1] - sim.plant[:, 1])
    print(f"\nHIL (EKF, noise off) vs offline simulation over {duration} s: "
          f"max position deviation {dev.max() * 1e3:.3f} mm")
    assert dev.max() <= 1e-3
    assert np.max(np.abs(hil.pos_err - np.interp(hil.t, sim.t, sim.pos_err))) < 2e-3


def test_lockstep_is_deterministic(demo_scenario) -> None:
    a = run_hil(demo_scenario, duration_s=0.5, noise=True, seed=4, keep_frames=True)
    b = run_hil(demo_scenario, duration_s=0.5, noise=True, seed=4, keep_frames=True)
    c = run_hil(demo_scenario, duration_s=0.5, noise=True, seed=5, keep_frames=True)
    ta, tb, tc = torque_frames(a.frames), torque_frames(b.frames), torque_frames(c.frames)
    assert len(ta) > 400
    assert ta == tb
    assert ta != tc                      # the noise does reach the torques


def _tail_rms(t: np.ndarray, err: np.ndarray, after: float) -> float:
    return float(np.sqrt(np.mean(err[t > after] ** 2)))


@pytest.mark.slow
def test_with_noise_it_still_tracks(demo_scenario) -> None:
    noisy = run_hil(demo_scenario, duration_s=12.0, noise=True)
    ideal = run_hil(demo_scenario, duration_s=12.0, noise=False)
    rms_noisy = _tail_rms(noisy.t, noisy.pos_err, 6.0)
    rms_ideal = _tail_rms(ideal.t, ideal.pos_err, 6.0)
    print(f"\nHIL demo scenario, position error RMS over 6-12 s: sensor noise on "
          f"{rms_noisy * 1e3:.1f} mm, off {rms_ideal * 1e3:.1f} mm "
          f"(the estimator dead-reckons with the calibrated radius), "
          f"{noisy.realtime_factor:.1f}x real time")
    assert noisy.final_state == "running"
    assert rms_noisy <= 1.2 * rms_ideal + 2e-3
    assert np.max(np.abs(noisy.tau_cmd)) <= 2.5 + 1e-9


@pytest.mark.slow
def test_demo_ekf_fed_loop_tracks_like_the_true_state_fed_one(demo_scenario) -> None:
    # the demo as shipped: 10 % mismatch, drive lag, noise, calibrated rolling radius
    hil = run_hil(demo_scenario, noise=True)
    sim = simulate_scenario(demo_scenario, duration_s=float(hil.t[-1]))
    tail = 0.75 * hil.t[-1]
    rms_hil, rms_sim = _tail_rms(hil.t, hil.pos_err, tail), _tail_rms(sim.t, sim.pos_err, tail)
    rms_all = float(np.sqrt(np.mean(hil.pos_err**2)))
    rms_all_sim = float(np.sqrt(np.mean(sim.pos_err**2)))
    print(f"\ndemo, law fed by the EKF over CAN vs by the true state offline: position error "
          f"RMS last quarter {rms_hil * 1e3:.1f} / {rms_sim * 1e3:.1f} mm "
          f"({rms_hil / rms_sim:.2f}x), whole run {rms_all * 1e3:.1f} / "
          f"{rms_all_sim * 1e3:.1f} mm ({rms_all / rms_all_sim:.2f}x)")
    assert hil.final_state == "running"
    assert rms_hil <= 1.5 * rms_sim
    assert rms_all <= 1.5 * rms_all_sim


@pytest.mark.slow
def test_with_noise_it_tracks_like_the_offline_simulation() -> None:
    scenario = _match_scenario()
    hil = run_hil(scenario, duration_s=12.0, noise=True)
    sim = simulate_scenario(scenario, duration_s=12.0)
    rms_hil = _tail_rms(hil.t, hil.pos_err, 6.0)
    rms_sim = _tail_rms(sim.t, sim.pos_err, 6.0)
    print(f"\nsensor noise on, EKF: position error RMS over 6-12 s {rms_hil * 1e3:.1f} mm, "
          f"offline simulation with the true state {rms_sim * 1e3:.1f} mm")
    assert hil.final_state == "running"
    assert rms_hil <= 2.0 * rms_sim
