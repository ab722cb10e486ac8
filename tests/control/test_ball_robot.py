"""Unit tests of the ball robot law (tilt cascade, firmware_py.control.ball_robot)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from firmware_py.config.typed import ConfigError, load_toml
from firmware_py.control import registry
from firmware_py.control.ball_robot import BallRobotLaw, Gains, make_law
from firmware_py.control.ball_robot_kernels import circle_position_eval, sigma_min_2x2
from firmware_py.control.interface import FAULT_NONE, FAULT_SINGULAR_GAIN
from firmware_py.control.registry import controller_config_from_mapping, load_controller_config

SCENARIO = Path(__file__).parents[2] / "hil_bench" / "scenarios" / "ball_robot.toml"
DT = 0.002


@pytest.fixture(scope="module")
def config():
    return load_controller_config(SCENARIO)


def _law(config, **law_changes) -> BallRobotLaw:
    gains = law_changes.pop("gains", None)
    law_cfg = config.law
    if gains:
        law_cfg = dataclasses.replace(law_cfg, gains=dataclasses.replace(law_cfg.gains, **gains))
    for key in ("limits", "adaptation"):
        if key in law_changes:
            sub = dataclasses.replace(getattr(law_cfg, key), **law_changes.pop(key))
            law_cfg = dataclasses.replace(law_cfg, **{key: sub})
    law_cfg = dataclasses.replace(law_cfg, **law_changes)
    return make_law(dataclasses.replace(config, law=law_cfg), DT)


def _on_reference(law: BallRobotLaw, t: float) -> np.ndarray:
    """Measured state exactly on the reference, shell at the desired rate, pendulum hanging."""
    meas = np.zeros(12)
    meas[0:5] = law.reference.at(t)[0:5]
    meas[5:8] = law.desired_velocity(t, meas, law.reset())
    return meas


def test_scenario_selects_the_robot_law(config):
    assert config.law.kind == "ball_robot"
    assert isinstance(config.law.gains, Gains)
    law = registry.make_law(config, DT)
    assert isinstance(law, BallRobotLaw)
    assert law.system == "ball" and law.n_tau == 2
    assert law.diag_names[:2] == ("fault", "sigma_min")
    assert law.reset().shape == (law.n_state,)


def test_bad_gain_is_reported_with_its_key():
    raw = load_toml(SCENARIO)
    raw["law"]["gains"]["tilt_max"] = 2.0
    with pytest.raises(ConfigError, match=r"law\.gains\.tilt_max"):
        controller_config_from_mapping(raw)


def test_sigma_min_2x2_matches_svd():
    rng = np.random.default_rng(7)
    for _ in range(200):
        m = rng.normal(size=(2, 2)) * 10.0 ** rng.uniform(-3, 3)
        ref = np.linalg.svd(m, compute_uv=False)[-1]
        assert sigma_min_2x2(m[0, 0], m[0, 1], m[1, 0], m[1, 1]) == pytest.approx(
            ref, rel=1e-6, abs=1e-12 * np.abs(m).max())


def test_closed_form_position_reference_matches_the_table_and_has_no_horizon(config):
    law = _law(config)
    r = law.reference
    row = np.empty(15)
    for t in np.linspace(0.0, config.scenario.duration_s, 37):
        circle_position_eval(float(t), r.amp, r.rate, r.R, *law.p0, row)
        tab = r.at(float(t))
        for rows in (slice(0, 2), slice(5, 7), slice(10, 12)):
            np.testing.assert_allclose(row[rows], tab[rows], atol=1e-9)
    # ten hours in: the law still sees the circle (a 0.64 m radius about its centre)
    t = 36000.0
    circle_position_eval(t, r.amp, r.rate, r.R, *law.p0, row)
    centre = np.array(law.p0) + np.array([-r.R * r.amp / r.rate, 0.0])
    assert np.hypot(*(row[0:2] - centre)) == pytest.approx(r.R * r.amp / r.rate, rel=1e-9)
    meas = np.zeros(12)
    meas[0:2] = row[0:2]
    meas[5:8] = law.desired_velocity(t, meas, law.reset())
    _, _, diag = law.step(t, meas, law.reset())
    assert diag[0] == FAULT_NONE and abs(diag[4]) < 1e-12 and abs(diag[5]) < 1e-12


def test_guard_trips_on_singular_cascade_gain(config):
    """At q2 = pi/2 the tilt -> shell acceleration map loses rank: fault, zero torque."""
    law = _law(config)
    meas = _on_reference(law, 0.0)
    meas[9] = math.pi / 2
    z = law.reset()
    tau, znew, diag = law.step(0.0, meas, z)
    assert diag[0] == FAULT_SINGULAR_GAIN
    assert diag[1] < 1e-9
    assert np.all(tau == 0.0)
    assert np.array_equal(znew, z)


def test_guard_trips_on_joint_gain_threshold(config):
    law = _law(config, gains={"sigma_M_min": 1e3})
    tau, _, diag = law.step(0.0, _on_reference(law, 0.0), law.reset())
    assert diag[0] == FAULT_SINGULAR_GAIN and np.all(tau == 0.0)


def test_paper_gain_singularity_is_not_one_of_the_cascade(config):
    """Point-mass pendulum at cos(tilt) = l / R: the paper's H loses rank (MODEL.md §2), the
    cascade's gains (tilt -> acceleration, joint gain M) do not, so the law keeps working."""
    model = dataclasses.replace(config.model, Jpc=0.0)
    law = make_law(dataclasses.replace(config, model=model), DT)
    meas = _on_reference(law, 0.0)
    meas[8] = math.acos(model.l / model.R)
    tau, _, diag = law.step(0.0, meas, law.reset())
    names = law.diag_names
    assert diag[names.index("sigma_H")] < 1e-6
    assert diag[0] == FAULT_NONE
    assert diag[1] > 10.0 and diag[names.index("sigma_M")] > 1e-3
    assert np.all(np.isfinite(tau)) and np.any(tau != 0.0)


def test_hanging_on_reference_gives_no_fault_and_small_torque(config):
    law = _law(config)
    for t in (0.0, 3.0):
        # on the reference the desired rate is the reference's omega_r (Section IV-C)
        w = law.desired_velocity(t, _on_reference(law, t), law.reset())
        rate = config.reference.omega_rate
        np.testing.assert_allclose(w, [math.cos(rate * t), -math.sin(rate * t), 0.0], atol=1e-9)
    tau, znew, diag = law.step(0.0, _on_reference(law, 0.0), law.reset())
    assert diag[0] == FAULT_NONE
    assert diag[1] > config.law.limits.sigma_min
    assert np.all(np.abs(tau) < 0.2)
    assert znew[0] == 1.0


def test_torque_limits_hold_for_wild_states(config):
    law = _law(config)
    rng = np.random.default_rng(3)
    lim = config.law.limits
    z = law.reset()
    prev = np.zeros(2)
    for k in range(500):
        meas = _on_reference(law, k * DT)
        meas[0:2] += rng.normal(scale=2.0, size=2)
        meas[5:8] += rng.normal(scale=5.0, size=3)
        meas[8:10] = rng.uniform(-0.6, 0.6, size=2)
        meas[10:12] = rng.normal(scale=3.0, size=2)
        tau, z, diag = law.step(k * DT, meas, z)
        assert diag[0] == FAULT_NONE
        assert np.all(np.abs(tau) <= lim.tau_max + 1e-12)
        assert np.all(np.abs(tau - prev) <= lim.tau_rate_max * DT + 1e-9)
        assert abs(diag[8]) <= config.law.gains.q_max and abs(diag[9]) <= config.law.gains.q_max
        assert diag[12] <= config.law.gains.tilt_max + 1e-12
        prev = tau


def test_projection_keeps_parameters_in_their_bound(config):
    """A persistent error drives the FAT integrators; projection holds each at the bound."""
    bound = 0.3
    # torque limits off: with the pendulum held still the joint loop would saturate and the
    # conditional integration would (rightly) stop the updates before they reach the bound
    law = _law(config, gains={"gamma_pos": 1.0, "gamma_acc": 5.0, "bound_pos": bound / 2},
               adaptation={"bound": bound, "sigma": 0.0},
               limits={"tau_max": None, "tau_rate_max": None})
    z = law.reset()
    meas = _on_reference(law, 0.0)
    meas[0] -= 0.02                   # 2 cm position error
    meas[5] += 0.05                   # shell-rate error
    for k in range(5000):
        _, z, diag = law.step(k * DT, meas, z)
        assert diag[0] == FAULT_NONE
    for name, b in (("ahat", bound / 2), ("dhat", bound)):
        theta = z[law.adapt_slices[name]].reshape(law.nb, 2)
        norms = np.linalg.norm(theta, axis=1)
        assert np.all(norms <= b + 1e-12)
        assert norms.max() == pytest.approx(b, rel=1e-9)        # it did reach the bound


def test_sigma_modification_leaks_parameters_without_error(config):
    # limits off: a slewing torque would (rightly) freeze the update, see the next test
    law = _law(config, adaptation={"sigma": 0.5, "bound": None},
               limits={"tau_max": None, "tau_rate_max": None})
    z = law.reset()
    sl = law.adapt_slices["dhat"]
    z[sl] = 1.0
    z[0] = 1.0                        # filter initialised
    t = 0.0
    meas = _on_reference(law, t)
    start = np.abs(z[sl]).sum()
    for _ in range(200):
        _, z, diag = law.step(t, meas, z)
    assert diag[0] == FAULT_NONE
    # no error and no saturation: only the leakage acts, dhat' = -gamma sigma dhat
    gamma = config.law.gains.gamma_acc * config.law.adaptation.gain
    expected = start * (1.0 - DT * gamma * 0.5) ** 200
    assert np.abs(z[sl]).sum() == pytest.approx(expected, rel=1e-3)


def test_updates_freeze_while_the_torque_saturates(config):
    law = _law(config, limits={"tau_max": 1e-3})
    z = law.reset()
    meas = _on_reference(law, 0.0)
    meas[5] += 0.3                    # a shell-rate error that asks for torque
    meas[0] -= 0.05                   # and a position error
    _, z1, diag = law.step(0.0, meas, z)
    assert diag[15] >= 2.0            # torque limit active
    for sl in law.adapt_slices.values():
        assert np.all(z1[sl] == 0.0)
    # the same state without the limit does adapt
    free = _law(config, limits={"tau_max": None, "tau_rate_max": None})
    _, z2, diag2 = free.step(0.0, meas, free.reset())
    assert diag2[15] == 0.0
    for sl in free.adapt_slices.values():
        assert np.any(z2[sl] != 0.0)


def test_nonadaptive_baseline_never_adapts(config):
    law = _law(config, adaptive=False)
    z = law.reset()
    meas = _on_reference(law, 0.0)
    meas[0] += 0.1
    for k in range(200):
        _, z, _ = law.step(k * DT, meas, z)
    for sl in law.adapt_slices.values():
        assert np.all(z[sl] == 0.0)


def test_step_is_deterministic(config):
    law = _law(config)
    meas = _on_reference(law, 1.0)
    meas[8] = 0.1
    a = law.step(1.0, meas, law.reset())
    b = law.step(1.0, meas, law.reset())
    for x, y in zip(a, b, strict=True):
        assert np.array_equal(x, y)


def test_continuous_rate_is_not_offered(config):
    law = _law(config)
    with pytest.raises(NotImplementedError):
        law.rate(0.0, _on_reference(law, 0.0), law.reset())
