"""Path references of the ball robot law (firmware_py.control.paths): feasible by
construction, exact derivatives, no horizon, refused at load with the reason."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from firmware_py.config.typed import ConfigError
from firmware_py.control import registry
from firmware_py.control.ball_robot import Gains
from firmware_py.control.ball_robot_kernels import reference_position_eval
from firmware_py.control.paths import (
    REF_PIECES,
    PathLimits,
    PathReference,
    ResolvedLimits,
    plan_waypoints,
    resolve_limits,
    robot_limits,
)
from firmware_py.control.registry import controller_config_from_mapping
from firmware_py.model.params import BallParams

SCEN = Path(__file__).resolve().parents[2] / "hil_bench" / "scenarios"
MODEL = BallParams(m=0.5, mp=1.0, R=0.2, l=0.15, g=9.81, Jpc=0.02)
LIM = ResolvedLimits(speed=1.0, acc=1.0, jerk=8.0)
STAIRS = [(0.0, 0.0), (0.5, 0.0), (0.5, 0.5), (1.0, 0.5), (1.0, 1.0), (0.5, 1.0), (0.5, 1.5),
          (0.0, 1.5), (0.0, 1.0)]


def _pieces(points, speed=0.3, tol=0.01, lim=LIM) -> PathReference:
    tab = plan_waypoints(points, speed, tol, lim)
    return PathReference("waypoints", REF_PIECES, np.zeros(5), tab, lim, tab[-1, 0])


def _raw(name: str) -> dict:
    return tomllib.loads((SCEN / f"{name}.toml").read_text())


def _profile(ref: PathReference, t_end: float, h: float = 1e-3):
    ts = np.arange(0.0, t_end, h)
    r = ref.sample(ts)
    return ts, r


def test_default_limits_follow_the_model():
    # shell rows of eq. (2) at rest: H_oo,xx = Js + (m + mp) R^2 - mp l R (thin shell)
    Js = 2.0 / 3.0 * MODEL.m * MODEL.R**2
    H = Js + (MODEL.m + MODEL.mp) * MODEL.R**2 - MODEL.mp * MODEL.l * MODEL.R
    k = MODEL.R * MODEL.mp * MODEL.g * MODEL.l / H
    a, j = robot_limits(MODEL, 0.6, 3.0)
    assert a == pytest.approx(k * math.sin(0.6), rel=1e-12)
    assert j == pytest.approx(k * 3.0, rel=1e-12)
    lim = resolve_limits(PathLimits(acc_share=0.5), MODEL, Gains())
    assert lim.acc == pytest.approx(0.5 * a) and lim.jerk == pytest.approx(0.5 * j)
    assert resolve_limits(PathLimits(acc_max=0.2), MODEL, Gains()).acc == 0.2


@pytest.mark.parametrize("tol", [0.0, 0.01, 0.03])
def test_waypoint_plan_respects_the_limits_and_passes_every_point(tol):
    ref = _pieces(STAIRS, tol=tol)
    ts, r = _profile(ref, ref.t_end + 1.0)
    v = np.hypot(r[:, 5], r[:, 6])
    a = np.hypot(r[:, 10], r[:, 11])
    jerk = np.hypot(*np.gradient(r[:, 10:12], ts, axis=0).T)
    assert v.max() <= 0.3 * (1 + 1e-9)
    assert a.max() <= LIM.acc * (1 + 1e-9)
    assert jerk.max() <= LIM.jerk * 1.01       # finite differences of an exact profile
    for p in STAIRS:
        # the blend passes within the tolerance (plus the 1 ms sampling at <= 0.3 m/s)
        assert np.hypot(r[:, 0] - p[0], r[:, 1] - p[1]).min() <= tol + 3e-4
    assert np.max(np.abs(np.diff(r[:, 0:2], axis=0))) <= 0.3 * 1e-3 * (1 + 1e-6)  # continuous


def test_pieces_are_continuous_with_exact_derivatives():
    ref = _pieces(STAIRS)
    tab = ref.table
    for t0 in tab[1:, 0]:                        # every joint between pieces
        lo, hi = ref.at(t0 - 1e-9), ref.at(t0)
        np.testing.assert_allclose(lo[[0, 1, 5, 6, 10, 11]], hi[[0, 1, 5, 6, 10, 11]],
                                   atol=2e-8)
    h = 1e-5
    for t in np.linspace(0.1, ref.t_end - 0.1, 37):
        r0, rm, rp = ref.at(t), ref.at(t - h), ref.at(t + h)
        np.testing.assert_allclose((rp[0:2] - rm[0:2]) / (2 * h), r0[5:7], atol=1e-6)
        np.testing.assert_allclose((rp[5:7] - rm[5:7]) / (2 * h), r0[10:12], atol=1e-4)


def test_a_path_that_ends_holds_its_end_at_rest_for_hours():
    ref = _pieces(STAIRS)
    for t in (ref.t_end, ref.t_end + 1.0, 36000.0):
        r = ref.at(t)
        np.testing.assert_allclose(r[0:2], STAIRS[-1], atol=1e-12)
        assert np.all(np.abs(r[[5, 6, 10, 11]]) < 1e-12)


def test_zero_tolerance_stops_on_every_waypoint():
    ref = _pieces(STAIRS, tol=0.0)
    ts, r = _profile(ref, ref.t_end, h=2e-3)
    for p in STAIRS:
        d = np.hypot(r[:, 0] - p[0], r[:, 1] - p[1])
        k = int(np.argmin(d))
        assert d[k] < 1e-3 and math.hypot(r[k, 5], r[k, 6]) < 0.01


def test_the_kernel_evaluates_the_same_reference_as_the_object():
    cfg = controller_config_from_mapping(_raw("figure8"))
    law = registry.make_law(cfg, 0.002)
    out = np.empty(15)
    for t in (0.0, 0.3, 7.7, 100.0, 36000.0):
        reference_position_eval(t, law.rkind, law.rp, law.rtab, out)
        np.testing.assert_array_equal(out, law.reference.at(t))


def test_lemniscate_starts_at_rest_has_exact_derivatives_and_no_horizon():
    cfg = controller_config_from_mapping(_raw("figure8"))
    ref = registry.make_law(cfg, 0.002).reference
    r0 = ref.at(0.0)
    assert np.all(r0 == 0.0)
    h = 1e-5
    for t in (0.5, 3.0, 17.0, 36000.0):
        rc, rm, rp = ref.at(t), ref.at(t - h), ref.at(t + h)
        np.testing.assert_allclose((rp[0:2] - rm[0:2]) / (2 * h), rc[5:7], atol=1e-6)
        np.testing.assert_allclose((rp[5:7] - rm[5:7]) / (2 * h), rc[10:12], atol=1e-5)
    ts, r = _profile(ref, 40.0, h=1e-2)
    assert np.hypot(r[:, 5], r[:, 6]).max() == pytest.approx(0.3, rel=1e-4)
    # periodic after the start: one period later the same point
    np.testing.assert_allclose(ref.at(50.0)[0:2], ref.at(50.0 + ref.period_s)[0:2], atol=1e-9)


def test_basis_window_follows_the_reference_unless_given():
    cfg = controller_config_from_mapping(_raw("figure8"))
    law = registry.make_law(cfg, 0.002)
    assert law.bparam == pytest.approx(law.reference.period_s)
    basis = dataclasses.replace(cfg.law.basis, window_s=7.0)
    law7 = registry.make_law(dataclasses.replace(cfg, law=dataclasses.replace(cfg.law,
                                                                              basis=basis)), 0.002)
    assert law7.bparam == 7.0


def test_circle_is_the_rolling_reference_under_its_new_name():
    raw = _raw("hil_demo")
    law_a = registry.make_law(controller_config_from_mapping(raw), 0.002)
    raw["reference"]["kind"] = "circle"
    law_b = registry.make_law(controller_config_from_mapping(raw), 0.002)
    meas = np.zeros(12)
    meas[0:2] = (0.01, -0.02)
    meas[5:7] = (0.3, -0.1)
    z = law_a.reset()
    for k in range(20):
        ta, za, _ = law_a.step(k * 0.002, meas, z)
        tb, zb, _ = law_b.step(k * 0.002, meas, z)
        np.testing.assert_array_equal(ta, tb)
        z = za


# ------------------------------------------------------------------ refused at load
def _with_reference(tmp_path: Path, **ref) -> dict:
    raw = _raw("waypoints")
    raw["reference"] = {"x0": [0.0, 0.0, 0.0, 0.0, 0.0], **ref}
    return raw


def test_a_lemniscate_faster_than_the_acceleration_limit_is_refused():
    raw = _raw("figure8")
    raw["reference"]["size"] = 0.2
    raw["reference"]["speed"] = 0.9
    raw["reference"]["limits"] = {"acc_max": 0.5}
    with pytest.raises(ConfigError, match=r"reference: acceleration .* exceeds the limit 0.5"):
        controller_config_from_mapping(raw)


def test_a_speed_above_the_limit_and_a_repeated_point_are_refused(tmp_path):
    raw = _with_reference(tmp_path, kind="waypoints", points=[[1.0, 0.0]], speed=2.0)
    with pytest.raises(ConfigError, match=r"reference.speed: 2.0 m/s is above the speed limit 1"):
        controller_config_from_mapping(raw)
    raw = _with_reference(tmp_path, kind="waypoints", points=[[1.0, 0.0], [1.0, 0.0]])
    with pytest.raises(ConfigError, match=r"point 2 \(1.0, 0.0\) repeats point 1"):
        controller_config_from_mapping(raw)


def _file_scenario(tmp_path: Path, text: str) -> Path:
    (tmp_path / "path.csv").write_text(text)
    raw = (SCEN / "waypoints.toml").read_text()
    start = raw.index("[reference]")
    end = raw.index("[initial]")
    raw = raw[:start] + ('[reference]\nkind = "path_file"\nfile = "path.csv"\nspeed = 0.3\n'
                         'x0 = [0.0, 0.0, 0.0, 0.0, 0.0]\n\n') + raw[end:]
    f = tmp_path / "scenario.toml"
    f.write_text(raw)
    return f


def test_path_files_load_relative_to_the_scenario(tmp_path):
    from firmware_py.control.registry import load_controller_config

    f = _file_scenario(tmp_path, "# a square\nx,y\n0,0\n0.5,0\n0.5,0.5\n0,0.5\n")
    law = registry.make_law(load_controller_config(f), 0.002)
    assert law.reference.at(1e4)[0:2].tolist() == [0.0, 0.5]
    ts = np.linspace(0, 8, 81)                   # from rest to rest, as a recorded run
    s = [(1.0 - math.cos(math.pi * t / 8.0)) / 2.0 for t in ts]
    f = _file_scenario(tmp_path, "t,x,y\n" + "\n".join(
        f"{t},{0.5 * u},{0.2 * u * u}" for t, u in zip(ts, s, strict=True)))
    law = registry.make_law(load_controller_config(f), 0.002)
    r = law.reference.at(4.0)
    assert r[0] == pytest.approx(0.25, abs=1e-4) and r[1] == pytest.approx(0.05, abs=1e-4)
    assert law.reference.at(9.0)[0:2] == pytest.approx([0.5, 0.2], abs=1e-12)


@pytest.mark.parametrize("text, match", [
    ("x,y\n0,0\n1,zero\n", r"path.csv:3: not a number in '1,zero'"),
    ("a,b\n0,0\n1,1\n", r"path.csv:1: header must be 'x,y' or 't,x,y'"),
    ("x,y\n0,0\n1\n", r"path.csv:3: expected 2 values, got 1"),
    ("t,x,y\n0,0,0\n1,0.1,0\n1,0.2,0\n", r"row 3: t = 1.0 does not increase"),
    ("t,x,y\n0,0,0\n1,0.1,0\n1.01,0.6,0\n2,0.6,0\n",
     r"rows 2-3 \(t = 1.000-1.010 s\): a jump, 50 m/s"),
    ("t,x,y\n0,0,0\n0.5,0,0\n1,0.4,0\n", r"rows 1-2 .*: acceleration .* exceeds the limit"),
    ("t,x,y\n0,0.5,0\n1,0.6,0\n", r"row 1 \(0.5, 0.0\) is 0.5 m from the start"),
    ("x,y\n", r"needs at least 2 rows"),
])
def test_malformed_and_infeasible_files_are_refused_with_the_reason(tmp_path, text, match):
    from firmware_py.control.registry import load_controller_config

    f = _file_scenario(tmp_path, text)
    with pytest.raises(ConfigError, match=match):
        load_controller_config(f)


def test_a_line_goes_from_rest_to_rest_and_holds_its_end():
    raw = _raw("waypoints")
    raw["reference"] = {"kind": "line", "length": 1.5, "heading_deg": 90.0, "speed": 0.4,
                        "x0": [0.2, 0.1, 0.0, 0.0, 0.0]}
    ref = registry.make_law(controller_config_from_mapping(raw), 0.002).reference
    ts, r = _profile(ref, ref.t_end + 1.0)
    assert np.all(np.abs(r[:, 0] - 0.2) < 1e-12)                # straight, along +y
    assert np.hypot(r[:, 5], r[:, 6]).max() == pytest.approx(0.4)
    np.testing.assert_allclose(ref.at(ref.t_end + 1.0)[[0, 1, 6, 11]], [0.2, 1.6, 0.0, 0.0],
                               atol=1e-12)
    assert r[0, 6] == 0.0 and r[0, 11] == 0.0                    # starts at rest
