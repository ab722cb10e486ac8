"""The ball robot law's learnt-frequency component (``[law.frequency] enabled`` on
``ball_robot``; firmware_py.control.ball_robot_kernels docstring, docs/control.md "The ball
robot's learnt frequency"): off by default, validated on load, a 0.4 Hz floor disturbance
tracked better with it than without, the fixed basis taken while the estimate has not
converged."""

from __future__ import annotations

import dataclasses
import tomllib

import numpy as np
import pytest

from firmware_py.control.ball_robot import LEARNT_FREQUENCY, make_law
from firmware_py.control.ball_robot_kernels import BALL_ROBOT_DIAG, LEARNT_DIAG, z_size
from firmware_py.control.interface import FAULT_NONE
from firmware_py.control.registry import controller_config_from_mapping
from hil_bench.scenario import scenario_from_mapping, scenario_path
from hil_bench.sim import simulate_scenario

DT = 0.002
W1, W2 = 2.51, 2.83          # 0.40 and 0.45 Hz floor bumps, below any term of the fixed basis


def _raw(learnt: dict | None = None) -> dict:
    raw = tomllib.loads(scenario_path("hil_demo").read_text())
    raw["law"]["integral"] = True
    if learnt is not None:
        raw["law"]["frequency"] = learnt
    return raw


def _settings(**changes) -> dict:
    cfg = dataclasses.replace(LEARNT_FREQUENCY, **changes)
    return {k: v for k, v in dataclasses.asdict(cfg).items() if v is not None}


def _floor(learnt: dict | None, duration_s: float = 40.0):
    """hil_demo (plant = model) with 1.2 / 1.0 rad/s^2 floor bumps at W1 / W2."""
    raw = _raw(learnt)
    raw["plant"]["params"] = dict(raw["model"])
    raw["plant"]["effects"].update({"dist_axis": [0, 1], "dist_amp": [1.2, 1.0],
                                    "dist_freq": [W1, W2], "dist_phase": [0.0, 0.5]})
    raw["scenario"]["duration_s"] = duration_s
    return simulate_scenario(scenario_from_mapping(raw))


def _tail_rms(res, last_s: float = 10.0) -> float:
    m = res.t >= res.t[-1] - last_s
    return float(np.sqrt(np.mean(res.pos_err[m] ** 2)))


def _diag(res, name: str) -> np.ndarray:
    return res.diag[:, list(res.diag_names).index(name)]


def test_off_by_default_and_the_layout_unchanged():
    law = make_law(controller_config_from_mapping(_raw()), DT)
    assert not law.fe and law.nb == law.nb_fixed == 3
    assert law.n_state == z_size(3) and law.diag_names == BALL_ROBOT_DIAG
    on = make_law(controller_config_from_mapping(_raw(_settings())), DT)
    assert on.fe and on.nb == 5 and on.diag_names == BALL_ROBOT_DIAG + LEARNT_DIAG
    assert on.integral_slice.start == z_size(5) - 4
    assert on.learnt_slice.stop == on.n_state


def test_validated_on_load():
    # the range must fit the sampling period (pre-warped SOGI)
    with pytest.raises(ValueError, match="w_max"):
        make_law(controller_config_from_mapping(_raw(_settings(w_max=1000.0))), DT)
    # any fixed basis kind takes the learnt pair (it is added, not followed)
    raw = _raw(_settings())
    raw["law"]["basis"] = {"kind": "chebyshev", "order": 2, "window_s": 20.0}
    assert make_law(controller_config_from_mapping(raw), DT).nb == 5
    # the hoop law keeps its own check: a learnt frequency there needs the fourier basis
    from firmware_py.config.typed import ConfigError

    hoop = tomllib.loads(scenario_path("hoop_robot").read_text())
    hoop["law"]["basis"] = {"kind": "chebyshev", "order": 2, "window_s": 2.0}
    hoop["law"]["frequency"] = {"enabled": True}
    with pytest.raises(ConfigError, match="fourier"):
        controller_config_from_mapping(hoop)


def test_first_step_is_the_fixed_law_while_the_gate_is_shut():
    plain = make_law(controller_config_from_mapping(_raw()), DT)
    learnt = make_law(controller_config_from_mapping(_raw(_settings())), DT)
    meas = np.zeros(12)
    meas[0:5] = plain.reference.at(0.3)[0:5]
    meas[0] -= 0.02
    meas[5:8] = [0.1, -0.2, 0.0]
    meas[8:12] = [0.05, -0.02, 0.1, 0.0]
    zp, zl = plain.reset(), learnt.reset()
    zp[0] = zl[0] = 1.0
    tp, zp1, dp = plain.step(0.3, meas, zp)
    tl, zl1, dl = learnt.step(0.3, meas, zl)
    assert dp[0] == FAULT_NONE and dl[0] == FAULT_NONE
    assert np.array_equal(tp, tl) and np.array_equal(dp, dl[:len(BALL_ROBOT_DIAG)])
    # the fixed rows adapt as the fixed law's; the learnt rows (gate 0, phi_L = 0) only leak
    nb = plain.nb
    a_l = zl1[learnt.adapt_slices["dhat"]].reshape(learnt.nb, 2)
    assert np.array_equal(a_l[:nb], zp1[plain.adapt_slices["dhat"]].reshape(nb, 2))
    assert np.all(a_l[nb:] == 0.0)


def test_a_slow_floor_disturbance_is_tracked_better_with_the_learnt_frequency():
    fixed, learnt = _floor(None), _floor(_settings())
    assert fixed.metrics()["completed"] and learnt.metrics()["completed"]
    e_fixed, e_learnt = _tail_rms(fixed), _tail_rms(learnt)
    # measured: 25.1 mm against 2.9 mm over the last 10 s of 40
    assert e_fixed > 0.015
    assert e_learnt < 0.25 * e_fixed
    tail = learnt.t >= 30.0
    for c, w in ((1, W1), (2, W2)):
        assert np.all(_diag(learnt, f"locked_{c}")[tail] == 1.0)
        assert np.all(_diag(learnt, f"gate_{c}")[tail] == 1.0)
        assert np.max(np.abs(_diag(learnt, f"w_basis_{c}")[tail] - w)) < 0.1
        assert np.max(np.abs(_diag(learnt, f"w_hat_{c}")[tail] - w)) < 0.1
    # convergence time: both estimators locked and the gates open within 15 s
    for c in (1, 2):
        t_open = learnt.t[np.argmax(_diag(learnt, f"gate_{c}") == 1.0)]
        assert 3.0 < t_open < 15.0


def test_the_fixed_basis_is_taken_when_the_estimate_does_not_converge():
    # a guard no estimate can meet: never locked, the gates stay shut and the law is the
    # fixed-basis law, bit for bit, over the whole run
    fixed = _floor(None, duration_s=12.0)
    never = _floor(_settings(guard_std=1e-9), duration_s=12.0)
    for c in (1, 2):
        assert np.all(_diag(never, f"locked_{c}") == 0.0)
        assert np.all(_diag(never, f"gate_{c}") == 0.0)
        assert _diag(never, f"w_basis_{c}") == pytest.approx(np.sqrt(30.0), abs=1e-9)
    assert np.array_equal(fixed.pos_err, never.pos_err)


def test_the_gate_closes_when_the_lock_is_lost():
    from firmware_py.control.ball_robot_learnt_kernels import gate_rate as _gate_rate

    assert _gate_rate(1.0, 0.5, 2.0) == 2.0 and _gate_rate(1.0, 1.0, 2.0) == 0.0
    assert _gate_rate(0.0, 0.5, 2.0) == -2.0 and _gate_rate(0.0, 0.0, 2.0) == 0.0
