"""The SOGI-FLL frequency estimator (firmware_py.control.frequency) on its own and in the hoop
robot law: convergence time and error on a chirp, a frequency step and two sinusoids; frozen
without excitation; bounded; the guard's fallback on white noise; the configuration."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from firmware_py.config.typed import ConfigError, load_toml
from firmware_py.control import registry
from firmware_py.control.basis import basis_eval, fourier_phase_eval
from firmware_py.control.frequency import FREQ_DIAG, FrequencyConfig, FrequencyEstimator
from firmware_py.control.registry import controller_config_from_mapping, load_controller_config

DT = 0.002
SCEN = Path(__file__).resolve().parents[2] / "hil_bench" / "scenarios"
CFG = FrequencyConfig(enabled=True, w_min=2.0, w_max=30.0, k=0.7, gain=0.5, amp_min=1e-3,
                      rate_max=1.0, guard_window_s=2.0, guard_std=0.1)


def _settle_time(t: np.ndarray, err: np.ndarray, tol: float) -> float:
    """First time after which |err| stays within tol (inf if it never does)."""
    out = np.nonzero(np.abs(err) > tol)[0]
    if out.size == 0:
        return float(t[0])
    return math.inf if out[-1] == t.size - 1 else float(t[out[-1] + 1])


def _run(u: np.ndarray, w_fix: float = 6.0, cfg: FrequencyConfig = CFG) -> dict:
    return FrequencyEstimator(cfg, w_fix, DT).run(u)


def test_a_sine_is_locked_on_exactly_and_the_fll_is_first_order() -> None:
    t = np.arange(0.0, 40.0, DT)
    h = _run(0.3 * np.sin(10.0 * t))
    err = h["w_hat"] - 10.0
    # the normalised FLL is w' = -gamma (w - w0): 4 rad/s to 1 % (0.1) in ln(40) / gamma s
    t_settle = _settle_time(h["t"], err, 0.1)
    assert 0.5 * math.log(40.0) / CFG.gain < t_settle < 1.5 * math.log(40.0) / CFG.gain
    assert np.max(np.abs(err[h["t"] > 30.0])) < 1e-6
    assert h["locked"][-1] and abs(h["w_basis"][-1] - 10.0) < 1e-6


def test_the_lock_is_exact_at_high_frequency_pre_warping() -> None:
    # without pre-warping the bilinear SOGI would lock (w h)^2 / 12 = 3.3e-3 relative too high
    t = np.arange(0.0, 30.0, DT)
    h = _run(np.sin(100.0 * t), w_fix=90.0, cfg=dataclasses.replace(CFG, w_max=150.0))
    assert abs(h["w_hat"][-1] - 100.0) < 1e-5 * 100.0


def test_chirp_is_tracked_with_the_lag_of_a_first_order_loop() -> None:
    t = np.arange(0.0, 60.0, DT)
    rate = 0.1  # rad/s^2, 5 -> 11 rad/s
    w = 5.0 + rate * t
    h = _run(np.sin(5.0 * t + 0.5 * rate * t**2), w_fix=8.0)
    err = h["w_hat"] - w
    t_settle = _settle_time(h["t"], err + rate / CFG.gain, 0.05)
    assert t_settle < 15.0, t_settle
    tail = h["t"] > 20.0
    lag = -np.mean(err[tail])
    assert lag == pytest.approx(rate / CFG.gain, rel=0.1)  # w' = -gamma (w - w0): lag r / gamma
    assert np.max(np.abs(err[tail])) < 1.2 * rate / CFG.gain + 0.02
    # a steady ramp is convergence to the guard (its spread is about the trend): the basis follows
    assert h["locked"][tail].all()
    assert np.max(np.abs(h["w_basis"][tail] - w[tail])) < 1.2 * rate / CFG.gain + 0.02


def test_frequency_step_converges_within_the_first_order_time() -> None:
    t = np.arange(0.0, 50.0, DT)
    w = np.where(t < 20.0, 8.0, 12.0)
    phase = np.cumsum(w) * DT
    h = _run(0.5 * np.sin(phase), w_fix=8.0)
    before = h["t"] < 20.0
    assert abs(h["w_hat"][before][-1] - 8.0) < 1e-4
    after = ~before
    t_settle = _settle_time(h["t"][after], h["w_hat"][after] - 12.0, 0.04) - 20.0
    assert t_settle < 1.5 * math.log(100.0) / CFG.gain, t_settle  # 1 % of the 4 rad/s step
    assert abs(h["w_hat"][-1] - 12.0) < 1e-4
    # the guard let the basis go while the estimate moved, and took it up again
    assert h["locked"][np.searchsorted(h["t"], 19.9)]
    assert not h["locked"][after].all()
    assert h["locked"][-1] and abs(h["w_basis"][-1] - 12.0) < 1e-4
    relock = _settle_time(h["t"][after], h["locked"][after] - 1.0, 0.5) - 20.0
    assert relock < t_settle + 2.0 * CFG.guard_window_s * math.log(16.0), relock


def test_two_sinusoids_the_dominant_one_is_tracked() -> None:
    t = np.arange(0.0, 60.0, DT)
    h = _run(np.sin(10.0 * t) + 0.4 * np.sin(17.0 * t + 0.3), w_fix=6.0)
    tail = h["t"] > 30.0
    assert abs(np.mean(h["w_hat"][tail]) - 10.0) < 5e-3
    assert np.std(h["w_hat"][tail]) < 0.1  # a ripple at the beat 7 rad/s, zero mean
    assert h["locked"][tail].all()
    # the basis phase does not see the ripple: its frequency stays near the dominant one
    assert np.max(np.abs(h["w_basis"][tail] - 10.0)) < 0.15


def test_no_excitation_freezes_the_estimate() -> None:
    t = np.arange(0.0, 20.0, DT)
    h = _run(np.zeros_like(t), w_fix=6.0)
    assert np.all(h["w_hat"] == 6.0) and not h["locked"].any() and np.all(h["w_basis"] == 6.0)
    # a sine that fades out: the estimate, its lock and the basis hold their last values
    t = np.arange(0.0, 60.0, DT)
    u = 0.5 * np.sin(10.0 * t) * np.exp(-np.maximum(t - 25.0, 0.0) / 2.0)
    h = _run(u, w_fix=6.0)
    quiet = h["amp"] < CFG.amp_min
    assert quiet[-1] and h["locked"][-1]
    i_fade = np.searchsorted(h["t"], 25.0)
    assert not quiet[i_fade]
    first_quiet = i_fade + int(np.argmax(quiet[i_fade:]))
    assert np.all(h["w_hat"][first_quiet:] == h["w_hat"][first_quiet])
    assert abs(h["w_hat"][-1] - 10.0) < 0.02 and abs(h["w_basis"][-1] - 10.0) < 0.02


@pytest.mark.parametrize("w_true, bound", [(45.0, 30.0), (1.0, 2.0)])
def test_the_estimate_stays_in_its_range_and_a_bound_is_no_lock(w_true: float,
                                                                bound: float) -> None:
    t = np.arange(0.0, 40.0, DT)
    h = _run(np.sin(w_true * t), w_fix=6.0)
    assert np.all((h["w_hat"] >= CFG.w_min) & (h["w_hat"] <= CFG.w_max))
    assert h["w_hat"][-1] == bound
    assert not h["locked"][t > 10.0].any() and h["w_basis"][-1] == 6.0


def test_white_noise_is_not_converging_and_the_basis_falls_back() -> None:
    rng = np.random.default_rng(7)
    t = np.arange(0.0, 120.0, DT)
    h = _run(rng.normal(size=t.size), w_fix=6.0)
    assert np.std(h["w_hat"][t > 10.0]) > 5 * CFG.guard_std  # the estimate wanders
    assert np.mean(h["locked"]) < 0.05
    assert np.mean(np.abs(h["w_basis"] - 6.0) < 1e-9) > 0.9


def test_phase_basis_equals_the_fixed_basis_at_a_constant_frequency() -> None:
    w, order = 10.0, 2
    phi_a, dphi_a, phi_b, dphi_b = (np.empty(5) for _ in range(4))
    for t in (0.0, 0.37, 12.5):
        basis_eval(2, order, 2.0 * math.pi / w, t, phi_a, dphi_a)
        fourier_phase_eval(order, w * t, w, phi_b, dphi_b)
        assert np.allclose(phi_a, phi_b, atol=1e-12) and np.allclose(dphi_a, dphi_b, atol=1e-10)


def test_off_by_default_and_the_law_state_is_unchanged() -> None:
    cfg = load_controller_config(SCEN / "hoop_robot.toml")
    assert not cfg.law.frequency.enabled
    law = registry.make_law(cfg, 0.002)
    assert law.n_state == 2 * law.nb + 1 and "w_hat" not in law.diag_names
    on = load_controller_config(SCEN / "hoop_robot_unknown.toml")
    law_on = registry.make_law(on, 0.002)
    assert law_on.diag_names[-len(FREQ_DIAG):] == FREQ_DIAG
    z = law_on.reset()
    assert z[law_on.freq_slice][3] == pytest.approx(6.0)  # the estimate starts 40 % low


def _mapping(**frequency: object) -> dict:
    raw = load_toml(SCEN / "hoop_robot_unknown.toml")
    raw["law"]["frequency"].update(frequency)
    return raw


@pytest.mark.parametrize("change, key", [
    ({"w_max": 1.0}, "law.frequency.w_max"),
    ({"w_init": 50.0}, "law.frequency.w_init"),
    ({"gain": 0.0}, "law.frequency.gain"),
    ({"signal": "tau"}, "law.frequency.signal"),
    ({"w_min": 7.0}, "law.basis.window_s"),
])
def test_config_errors_name_the_key(change: dict, key: str) -> None:
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        controller_config_from_mapping(_mapping(**change))


def test_a_learnt_frequency_needs_the_fourier_basis() -> None:
    raw = _mapping()
    raw["law"]["basis"] = {"kind": "chebyshev", "order": 4, "window_s": 2.0}
    with pytest.raises(ConfigError, match=r"law\.frequency\.enabled"):
        controller_config_from_mapping(raw)


def test_hoop_robot_learns_the_disturbance_frequency_in_closed_loop() -> None:
    from hil_bench.scenario import load_scenario
    from hil_bench.sim import simulate_scenario

    sc = load_scenario(SCEN / "hoop_robot_unknown.toml")
    r = simulate_scenario(sc, adaptive=True, duration_s=60.0)
    assert r.completed
    iw, ib, il = (r.diag_names.index(n) for n in ("w_hat", "w_basis", "locked"))
    late = r.t > 40.0
    assert np.all(np.abs(r.diag[late, iw] - 10.0) < 0.2)
    assert np.all(r.diag[late, il] == 1.0) and np.all(np.abs(r.diag[late, ib] - 10.0) < 0.1)
