"""The non-adaptive ball robot law with integral action (``[law] integral = true``): the
campaign's strong baseline (firmware_py.control.ball_robot_kernels, docs/control.md)."""

from __future__ import annotations

import dataclasses
import math
import tomllib

import numpy as np
import pytest

from firmware_py.config.typed import ConfigError
from firmware_py.control.ball_robot import make_law
from firmware_py.control.ball_robot_kernels import GI_BOUND, GI_BOUND_POS, GI_KIP, GI_KIW
from firmware_py.control.interface import FAULT_NONE
from firmware_py.control.registry import controller_config_from_mapping
from hil_bench.scenario import scenario_from_mapping, scenario_path
from hil_bench.sim import simulate_scenario

DT = 0.002


def _raw() -> dict:
    return tomllib.loads(scenario_path("hil_demo").read_text())


def _law(variant: str, **gains):
    raw = _raw()
    raw["law"]["adaptive"] = variant == "adaptive"
    raw["law"]["integral"] = variant == "integral"
    raw["law"]["gains"].update(gains)
    return make_law(controller_config_from_mapping(raw), DT)


def _on_reference(law, t: float) -> np.ndarray:
    meas = np.zeros(12)
    meas[0:5] = law.reference.at(t)[0:5]
    meas[5:8] = law.desired_velocity(t, meas, law.reset())
    return meas


def _model_plant(variant: str, effects: dict, omega_amp: float, duration_s: float):
    """hil_demo with the true plant equal to the model, only ``effects`` acting."""
    raw = _raw()
    raw["plant"]["params"] = dict(raw["model"])
    raw["plant"]["effects"] = effects
    raw["reference"]["omega_amp"] = omega_amp
    raw["scenario"]["duration_s"] = duration_s
    raw["law"]["adaptive"] = variant == "adaptive"
    raw["law"]["integral"] = variant == "integral"
    return simulate_scenario(scenario_from_mapping(raw))


def _slope(deg: float) -> dict:
    p = _raw()["model"]
    force = (p["m"] + p["mp"]) * p["g"] * math.sin(math.radians(deg))
    return {"external_torque": [0.0, p["R"] * force, 0.0]}     # downhill along +x


def test_only_the_integral_variant_packs_integral_gains():
    for variant in ("adaptive", "nonadaptive"):
        law = _law(variant)
        assert law.gv[GI_KIP] == 0.0 and law.gv[GI_KIW] == 0.0 and not law.integral
    law = _law("integral", ki_p=0.3, ki_w=5.0)
    assert law.integral and law.gv[GI_KIP] == 0.3 and law.gv[GI_KIW] == 5.0
    assert law.n_state == law.integral_slice.stop


def test_integral_states_follow_the_errors_and_adapt_nothing():
    law = _law("integral", ki_p=0.3, ki_w=5.0)
    z = law.reset()
    meas = _on_reference(law, 0.0)
    z[0] = 1.0                              # filter initialised at the measured pendulum
    meas[0] -= 0.01                         # position error e_p = (0.01, 0)
    _, z1, diag = law.step(0.0, meas, z)
    assert diag[0] == FAULT_NONE and diag[15] == 0.0
    xi = z1[law.integral_slice]
    # forward Euler of xi_p' = ki_p e_p, xi_w' = ki_w e_w from zero
    assert xi[0:2] == pytest.approx(DT * 0.3 * diag[4:6], rel=1e-12)
    assert xi[2:4] == pytest.approx(DT * 5.0 * diag[6:8], rel=1e-12)
    assert xi[0] != 0.0
    for sl in law.adapt_slices.values():
        assert np.all(z1[sl] == 0.0)


def test_integral_states_stay_zero_for_the_other_variants():
    for variant in ("adaptive", "nonadaptive"):
        law = _law(variant)
        z = law.reset()
        meas = _on_reference(law, 0.0)
        meas[0] += 0.1
        for k in range(50):
            _, z, _ = law.step(k * DT, meas, z)
        assert np.all(z[law.integral_slice] == 0.0)


def test_integral_freezes_while_the_torque_saturates_and_is_bounded():
    law = _law("integral")
    meas = _on_reference(law, 0.0)
    meas[5] += 0.3
    meas[0] -= 0.05
    raw = _raw()
    raw["law"].update(adaptive=False, integral=True)
    raw["law"]["limits"]["tau_max"] = 1e-3
    tight = make_law(controller_config_from_mapping(raw), DT)
    _, z1, diag = tight.step(0.0, meas, tight.reset())
    assert diag[15] >= 2.0 and np.all(z1[tight.integral_slice] == 0.0)
    # a persistent error: the integral states end on their projection bounds (small ones,
    # so that the integrators do not saturate the tilt first)
    raw = _raw()
    raw["law"].update(adaptive=False, integral=True)
    raw["law"]["gains"].update(ki_p=50.0, ki_w=500.0, bound_pos=1e-4)
    raw["law"]["adaptation"]["bound"] = 1e-3
    del raw["law"]["limits"]["tau_max"], raw["law"]["limits"]["tau_rate_max"]
    big = make_law(controller_config_from_mapping(raw), DT)
    z = big.reset()
    meas = _on_reference(big, 0.0)
    meas[0] -= 0.02
    for _ in range(400):
        _, z, diag = big.step(0.0, meas, z)
        assert diag[15] == 0.0
    xi = z[big.integral_slice]
    assert np.linalg.norm(xi[0:2]) == pytest.approx(big.gv[GI_BOUND_POS], rel=1e-12)
    assert np.linalg.norm(xi[2:4]) == pytest.approx(big.gv[GI_BOUND], rel=1e-12)


@pytest.mark.parametrize("omega_amp", [0.0, 1.0])
def test_integral_removes_the_steady_error_of_a_constant_slope(omega_amp):
    # holding a point (0) and rolling the circle (1) on a 3 deg slope, plant = model: the
    # plain non-adaptive law keeps a steady error (its loops are proportional), integral
    # action takes it out
    plain = _model_plant("nonadaptive", _slope(3.0), omega_amp, 30.0).metrics()
    integ = _model_plant("integral", _slope(3.0), omega_amp, 30.0).metrics()
    assert plain["completed"] and integ["completed"]
    assert plain["rms_e_tail"] > 0.1
    assert integ["rms_e_tail"] < 1e-3
    assert integ["max_abs_e_tail"] < 1e-3


def test_integral_stays_bounded_on_a_sinusoidal_disturbance():
    effects = {"dist_axis": [0, 1], "dist_amp": [1.0, 1.0], "dist_freq": [3.0, 7.0],
               "dist_phase": [0.0, 1.0]}
    res = _model_plant("integral", effects, 1.0, 80.0)
    plain = _model_plant("nonadaptive", effects, 1.0, 80.0).metrics()
    m = res.metrics()
    assert m["completed"]
    e, t = res.pos_err, res.t
    late, earlier = e[t >= 60.0], e[(t >= 40.0) & (t < 60.0)]
    assert late.max() <= 1.1 * earlier.max()            # no growth, no drift
    assert m["max_abs_e_tail"] < 2.0 * plain["max_abs_e_tail"]
    assert m["max_abs_e_tail"] < 0.05
    xi = res.z[:, slice(res.z.shape[1] - 4, res.z.shape[1])]
    assert np.all(np.isfinite(xi)) and np.abs(xi).max() < 20.0


def test_integral_is_validated_on_load():
    raw = _raw()
    raw["law"]["integral"] = "yes"
    with pytest.raises(ConfigError, match=r"law\.integral"):
        controller_config_from_mapping(raw)
    raw = _raw()
    raw["law"]["adaptive"] = False
    raw["law"]["integral"] = True
    raw["law"]["gains"]["ki_w"] = -1.0
    with pytest.raises(ConfigError, match=r"law\.gains\.ki_w"):
        controller_config_from_mapping(raw)
    hoop = tomllib.loads(scenario_path("hoop_robot").read_text())
    hoop["law"]["adaptive"] = False
    hoop["law"]["integral"] = True
    with pytest.raises(ConfigError, match=r"law\.integral.*ball_robot"):
        controller_config_from_mapping(hoop)


def test_replace_with_both_flags_gives_the_adaptive_integral_law():
    # with adaptive = true as well: the adaptive_integral variant
    # (tests/control/test_ball_robot_adaptive_integral.py)
    raw = _raw()
    cfg = controller_config_from_mapping(raw)
    both = dataclasses.replace(cfg, law=dataclasses.replace(cfg.law, integral=True))
    law = make_law(both, DT)
    assert law.adaptive and law.integral and law.gv[GI_KIP] == 0.25 and law.gv[GI_KIW] == 4.0
