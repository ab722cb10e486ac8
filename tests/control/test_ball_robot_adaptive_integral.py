"""The adaptive ball robot law with integral action (``[law] adaptive = true, integral =
true``, campaign law variant ``adaptive_integral``; firmware_py.control.ball_robot_kernels,
docs/control.md)."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from firmware_py.config.typed import ConfigError
from firmware_py.control.ball_robot import make_law
from firmware_py.control.ball_robot_kernels import GI_KIP, GI_KIW
from firmware_py.control.interface import FAULT_NONE
from firmware_py.control.registry import controller_config_from_mapping
from hil_bench.scenario import scenario_from_mapping, scenario_path
from hil_bench.sim import simulate_scenario

DT = 0.002


def _raw() -> dict:
    return tomllib.loads(scenario_path("hil_demo").read_text())


def _law(integral: bool, **gains):
    raw = _raw()
    raw["law"]["adaptive"] = True
    raw["law"]["integral"] = integral
    raw["law"]["gains"].update(gains)
    return make_law(controller_config_from_mapping(raw), DT)


def _on_reference(law, t: float) -> np.ndarray:
    meas = np.zeros(12)
    meas[0:5] = law.reference.at(t)[0:5]
    meas[5:8] = law.desired_velocity(t, meas, law.reset())
    return meas


def _slope_hold(integral: bool, duration_s: float):
    """hil_demo holding a point on a 3 deg slope, the true plant equal to the model."""
    raw = _raw()
    p = raw["model"]
    force = (p["m"] + p["mp"]) * p["g"] * math.sin(math.radians(3.0))
    raw["plant"]["params"] = dict(p)
    raw["plant"]["effects"] = {"external_torque": [0.0, p["R"] * force, 0.0]}
    raw["reference"]["omega_amp"] = 0.0
    raw["scenario"]["duration_s"] = duration_s
    raw["law"]["adaptive"] = True
    raw["law"]["integral"] = integral
    return simulate_scenario(scenario_from_mapping(raw))


def test_both_on_is_accepted_and_packs_the_integral_gains():
    law = _law(True, ki_p=0.3, ki_w=5.0)
    assert law.adaptive and law.integral
    assert law.gv[GI_KIP] == 0.3 and law.gv[GI_KIW] == 5.0
    plain = _law(False)
    assert not plain.integral and plain.gv[GI_KIP] == 0.0 and plain.gv[GI_KIW] == 0.0
    hoop = tomllib.loads(scenario_path("hoop_robot").read_text())
    hoop["law"]["integral"] = True
    with pytest.raises(ConfigError, match=r"law\.integral.*ball_robot"):
        controller_config_from_mapping(hoop)


def test_one_step_adapts_and_integrates_side_by_side():
    both, plain = _law(True, ki_p=0.3, ki_w=5.0, gamma_pos=0.2), _law(False, gamma_pos=0.2)
    meas = _on_reference(both, 0.0)
    meas[0] -= 0.01
    z = both.reset()
    z[0] = 1.0
    tau_b, zb, db = both.step(0.0, meas, z.copy())
    tau_a, za, da = plain.step(0.0, meas, z.copy())
    assert db[0] == FAULT_NONE and db[15] == 0.0 and da[15] == 0.0
    # from xi = 0 the errors and the FAT updates are those of the adaptive law ...
    assert db[4:8] == pytest.approx(da[4:8], rel=1e-12)
    for sl in both.adapt_slices.values():
        assert np.any(zb[sl] != 0.0)
        assert zb[sl] == pytest.approx(za[sl], rel=1e-12)
    # ... the integral states take the forward Euler step of xi' = ki e ...
    xi = zb[both.integral_slice]
    assert xi[0:2] == pytest.approx(DT * 0.3 * db[4:6], rel=1e-12)
    assert xi[2:4] == pytest.approx(DT * 5.0 * db[6:8], rel=1e-12)
    assert np.all(za[plain.integral_slice] == 0.0)
    # ... and omega_d' carries ki_p e_p, so the commanded tilt differs
    assert not np.allclose(db[13:15], da[13:15], rtol=1e-9, atol=0.0)
    # xi enters v_d and alpha: a non-zero xi moves alpha by xi_w plus what xi_p does
    z2 = z.copy()
    z2[both.integral_slice] = [0.0, 0.0, 0.1, -0.2]
    _, _, d2 = both.step(0.0, meas, z2)
    assert d2[13:15] - db[13:15] == pytest.approx([0.1, -0.2], rel=1e-9)


def test_the_integral_takes_the_constant_from_the_leaky_fat_term():
    # on a constant slope the sigma-modification leaves the adaptive law a steady error; with
    # the integral added the leakage empties dhat into xi and the error goes (docstring)
    t_end = 120.0
    errs = {}
    for integral in (False, True):
        res = _slope_hold(integral, t_end)
        assert res.metrics()["completed"]
        e, t = res.pos_err, res.t
        errs[integral] = [float(np.sqrt(np.mean(e[(t >= s) & (t < s + 10.0)] ** 2)))
                          for s in (20.0, t_end - 10.0)]
        if integral:
            xi = res.z[:, -4:]
            assert np.all(np.isfinite(xi))
    adaptive, both = errs[False], errs[True]
    assert adaptive[1] > 3e-3                          # the leak's steady error stays
    assert both[1] < 0.5e-3 and both[1] < 0.1 * adaptive[1]
    assert both[1] < 0.5 * both[0]                     # still decaying, not parked


def test_stays_bounded_on_a_sinusoidal_disturbance():
    raw = _raw()
    raw["plant"]["params"] = dict(raw["model"])
    raw["plant"]["effects"] = {"dist_axis": [0, 1], "dist_amp": [1.0, 1.0],
                               "dist_freq": [3.0, 7.0], "dist_phase": [0.0, 1.0]}
    raw["scenario"]["duration_s"] = 80.0
    raw["law"]["integral"] = True
    res = simulate_scenario(scenario_from_mapping(raw))
    m = res.metrics()
    assert m["completed"] and m["max_abs_e_tail"] < 0.05
    e, t = res.pos_err, res.t
    assert e[t >= 60.0].max() <= 1.1 * e[(t >= 40.0) & (t < 60.0)].max()
    assert np.all(np.isfinite(res.z[:, -4:]))
