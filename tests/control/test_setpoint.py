"""Live velocity setpoints (firmware_py.control.setpoint): within the path limits whatever
arrives, a timeout brakes to rest in the predicted distance (state holding), and the ball
robot law follows the result on the realistic plant."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from firmware_py.control.paths import ResolvedLimits
from firmware_py.control.setpoint import (
    BRAKING,
    DRIVING,
    HOLDING,
    SetpointGenerator,
    braking_distance,
)
from hil_bench.scenario import load_scenario

LIM = ResolvedLimits(speed=0.5, acc=1.0, jerk=8.0)
DT = 0.002
SCEN = Path(__file__).parents[2] / "hil_bench" / "scenarios" / "waypoints.toml"


def _run(gen: SetpointGenerator, n: int, operator) -> np.ndarray:
    rows = []
    for k in range(n):
        t = k * DT
        operator(gen, t)
        gen.advance(t)
        rows.append(np.concatenate([gen.reference.at(t), [t]]))
    return np.array(rows)


def test_fuzzed_setpoints_never_leave_the_limits():
    rng = np.random.default_rng(3)
    gen = SetpointGenerator((0.0, 0.0), LIM, DT)
    junk = [math.nan, math.inf, -math.inf, 1e300, -1e300, 0.0]

    def operator(g, t):
        if rng.random() < 0.05:
            vx, vy = rng.normal(0.0, 2.0, 2)
            if rng.random() < 0.2:
                vx = junk[rng.integers(len(junk))]
            accepted = g.command(t, float(vx), float(vy))
            assert accepted == (math.isfinite(vx) and math.isfinite(vy))

    r = _run(gen, 20000, operator)
    v = np.hypot(r[:, 5], r[:, 6])
    a = np.hypot(r[:, 10], r[:, 11])
    jerk = np.hypot(*(np.diff(r[:, 10:12], axis=0) / DT).T)
    assert np.all(np.isfinite(r))
    assert v.max() <= LIM.speed * (1 + 1e-6) + LIM.jerk * DT * DT
    assert a.max() <= LIM.acc * (1 + 1e-9)
    assert jerk.max() <= LIM.jerk * (1 + 1e-6)
    # positions are the integral of the velocities (the reference is one smooth motion)
    dp = np.diff(r[:, 0:2], axis=0)
    np.testing.assert_allclose(dp, 0.5 * (r[1:, 5:7] + r[:-1, 5:7]) * DT, atol=1e-6)


def test_fuzzed_target_points_and_setpoints_never_leave_the_limits():
    rng = np.random.default_rng(11)
    gen = SetpointGenerator((0.0, 0.0), LIM, DT)
    junk = [math.nan, math.inf, -math.inf, 0.0]

    def operator(g, t):
        u = rng.random()
        if u < 0.01:                                # a target anywhere in the frame's range
            x, y = rng.uniform(-30.0, 30.0, 2) if rng.random() < 0.3 else rng.normal(0, 1, 2)
            speed = float(rng.choice([0.0, 0.05, 0.3, 0.75, -0.1, junk[rng.integers(4)]]))
            if rng.random() < 0.1:
                x = junk[rng.integers(len(junk))]
            ok = g.target(t, float(x), float(y), speed)
            assert ok == (math.isfinite(x) and math.isfinite(speed) and speed >= 0.0)
        elif u < 0.015:
            g.command(t, *(float(v) for v in rng.normal(0.0, 0.5, 2)))

    r = _run(gen, 30000, operator)
    v = np.hypot(r[:, 5], r[:, 6])
    a = np.hypot(r[:, 10], r[:, 11])
    assert np.all(np.isfinite(r))
    assert v.max() <= LIM.speed * (1 + 1e-6) + LIM.jerk * DT * DT
    assert a.max() <= LIM.acc * (1 + 1e-9)
    # one smooth motion: continuous velocity, positions the integral of it
    assert np.abs(np.diff(r[:, 5:7], axis=0)).max() <= LIM.acc * DT * (1 + 1e-6)
    dp = np.diff(r[:, 0:2], axis=0)
    np.testing.assert_allclose(dp, 0.5 * (r[1:, 5:7] + r[:-1, 5:7]) * DT, atol=1e-6)


def test_a_target_point_is_reached_at_rest_and_held_without_more_frames():
    gen = SetpointGenerator((0.2, -0.1), LIM, DT, timeout_s=0.3)
    states = []

    def operator(g, t):
        if t == 0.1:
            assert g.target(t, 1.7, 0.9, 0.3)        # once: a destination, no timeout
        states.append(g.state)

    r = _run(gen, 6000, operator)
    t = r[:, -1]
    v = np.hypot(r[:, 5], r[:, 6])
    jerk = np.hypot(*(np.diff(r[:, 10:12], axis=0) / DT).T)
    arrive = states.index(HOLDING, states.index(DRIVING))
    assert t[arrive] < 11.0 and set(states[arrive:]) == {HOLDING}
    assert np.all(r[arrive:, 0:2] == (1.7, 0.9)) and np.all(v[arrive:] == 0.0)
    assert 0.3 - 1e-9 <= v.max() <= 0.3 + 1e-9                  # the cruise asked for
    assert np.hypot(r[:, 10], r[:, 11]).max() <= LIM.acc * (1 + 1e-9)
    assert jerk.max() <= LIM.jerk * (1 + 1e-6)
    # along the straight line from the start to the point
    d = r[:, 0:2] - (0.2, -0.1)
    u = np.array([1.5, 1.0]) / np.hypot(1.5, 1.0)
    assert np.abs(d[:, 0] * u[1] - d[:, 1] * u[0]).max() < 1e-9
    assert gen.target(t[-1], 1.7, 0.9) and gen.state == DRIVING       # there already
    gen.advance(t[-1] + DT)
    assert gen.state == HOLDING and gen.p == [1.7, 0.9]


def test_a_target_while_driving_brakes_first_and_a_setpoint_takes_over_smoothly():
    gen = SetpointGenerator((0.0, 0.0), LIM, DT, timeout_s=0.3)
    states = []

    def operator(g, t):
        k = round(t / DT)
        if k < 1000 and k % 25 == 0:
            g.command(t, 0.0, 0.4)                  # driving along +y
        if k == 1000:
            g.target(t, 1.0, 0.0)                   # then to a point off to the side
        if k >= 2500 and k % 25 == 0:
            g.command(t, -0.1, 0.0)                 # cancelled by a velocity on the way
        states.append(g.state)

    r = _run(gen, 3500, operator)
    v = r[:, 5:7]
    assert np.abs(np.diff(v, axis=0)).max() <= LIM.acc * DT * (1 + 1e-6)
    k_rest = 1000 + int(np.argmax(np.hypot(*v[1000:].T) == 0.0))   # braked to rest first
    assert k_rest > 1000 and r[k_rest, 1] > r[1000, 1]
    assert v[k_rest + 200, 0] > 0.05                                # then toward x = 1
    assert states[2400] == DRIVING and v[2499, 0] > 0.05
    assert v[-1, 0] == pytest.approx(-0.1, abs=1e-9) and states[-1] == DRIVING


@pytest.mark.parametrize("speed", [0.05, 0.3, 0.5])
def test_timeout_brakes_to_rest_within_the_predicted_distance_then_resumes(speed):
    gen = SetpointGenerator((0.0, 0.0), LIM, DT, timeout_s=0.3)
    states = []

    def operator(g, t):
        if t < 3.0 or t >= 6.0:
            g.command(t, speed, 0.0) if t < 3.0 else g.command(t, 0.0, 0.1)
        states.append(g.state)

    r = _run(gen, 3500, operator)
    t = r[:, -1]
    last_cmd = np.searchsorted(t, 3.0) - 1
    x_at_timeout = r[np.searchsorted(t, t[last_cmd] + 0.3), 0]
    x_stop = r[np.searchsorted(t, 5.9), 0]
    predicted = braking_distance(speed, LIM)
    assert x_stop - x_at_timeout == pytest.approx(predicted, rel=0.02, abs=2e-4)
    k = np.searchsorted(t, 5.9)
    assert states[k] == HOLDING and abs(r[k, 5]) < 1e-9
    assert BRAKING in states[:k] and DRIVING in states[k:]
    assert r[-1, 6] > 0.05                          # resumed, in +y


@pytest.mark.slow
def test_the_law_follows_setpoints_and_stops_on_timeout():
    from hil_bench.sim.operator import run_setpoints

    sc = load_scenario(SCEN)

    def script(t):
        if t < 6.0:
            return 0.25, 0.1
        if 10.0 <= t < 12.0:
            return -0.2, 0.0
        return None

    run = run_setpoints(sc, script, 14.0, timeout_s=0.3)
    t, lim = run.t, run.limits
    assert run.faults == 0
    assert np.abs(run.tau).max() <= sc.law.limits.tau_max
    assert np.abs(run.q).max() <= sc.law.gains.q_max
    k_out, k_stop = np.searchsorted(t, 6.3), np.searchsorted(t, 9.9)
    assert run.states[k_stop] == HOLDING and BRAKING in run.states[k_out:k_stop]
    v = math.hypot(0.25, 0.1)
    predicted = braking_distance(v, lim)
    ref_travel = np.hypot(*(run.p_ref[k_stop] - run.p_ref[k_out]))
    robot_travel = np.hypot(*(run.p[k_stop] - run.p[k_out]))
    assert ref_travel == pytest.approx(predicted, rel=0.05)
    assert robot_travel == pytest.approx(predicted, abs=0.03)   # within the tracking error
    err = np.hypot(*(run.p - run.p_ref).T)
    assert err[np.searchsorted(t, 8.0):k_stop].max() < 0.03    # held where it stopped
    assert run.p_ref[-1, 0] < run.p_ref[k_stop, 0] - 0.2        # resumed on the next setpoints


@pytest.mark.slow
def test_the_law_reaches_a_target_point_within_2_cm_and_holds_it():
    from hil_bench.sim.operator import To, run_setpoints

    sc = load_scenario(SCEN)
    x0, y0 = (float(v) for v in sc.reference.x0[:2])
    goal = (x0 + 1.2, y0 - 0.7)

    def script(t):
        return To(*goal, 0.3) if abs(t - 0.5) < 1e-9 else None      # one frame

    run = run_setpoints(sc, script, 16.0, timeout_s=0.3)
    t = run.t
    assert run.faults == 0
    assert np.abs(run.tau).max() <= sc.law.limits.tau_max
    assert np.abs(run.q).max() <= sc.law.gains.q_max
    k_arrive = run.states.index(HOLDING, run.states.index(DRIVING))
    assert np.all(run.p_ref[k_arrive:] == goal)
    err = np.hypot(*(run.p[k_arrive:] - goal).T)
    k_settle = np.searchsorted(t, t[k_arrive] + 2.0)
    print(f"arrived {t[k_arrive]:.2f} s, error at arrival {err[0]:.4f} m, "
          f"max after 2 s {err[k_settle - k_arrive:].max():.4f} m, end {err[-1]:.4f} m, "
          f"peak speed {np.hypot(*run.v_ref.T).max():.3f} m/s")
    assert t[-1] - t[k_arrive] > 4.0
    assert err[k_settle - k_arrive:].max() < 0.02                  # reached and held
    assert np.hypot(*run.v_ref.T).max() <= 0.3 + 1e-9
