"""A scripted operator over the bus (lock-step HIL, realistic plant, EKF-fed controller):
setpoints drive the robot, their timeout brakes it to rest within the predicted distance
(no fault), the next setpoints resume (docs/ball-robot.md §10)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import can_protocol as cp
from firmware_py.control.ball_robot import make_law
from firmware_py.control.setpoint import braking_distance
from hil_bench.hil.operator import ScriptedOperator
from hil_bench.hil.run import run_hil
from hil_bench.scenario import load_scenario, scenario_path


def script(t: float):
    if t < 6.0:
        return 0.25, 0.1
    if 10.0 <= t < 12.0:
        return -0.2, 0.0
    return None


@pytest.mark.slow
def test_setpoints_over_the_bus_drive_stop_and_resume():
    sc = load_scenario(scenario_path("teleop"))
    op = ScriptedOperator(script)
    res = run_hil(sc, duration_s=14.0, operator=op, keep_frames=True)
    assert res.final_state == "running" and res.fault_reason is None
    assert 150 <= op.sent <= 170                     # 20 Hz over 8 s of setpoints
    # what the bus says: HOLDING from the timeout to the next setpoint, never a fault
    rx, t_first = cp.Receiver(sc.bus or cp.BusConfig()), res.frames[0].timestamp
    status = [(m.timestamp - t_first, f.state, f.fault_reason) for m in res.frames
              if isinstance(f := rx.decode(m), cp.ControllerStatus)]
    H, R = cp.ControllerState.HOLDING, cp.ControllerState.RUNNING
    assert all(r == cp.FaultReason.NONE for _, _, r in status)
    assert {s for t, s, _ in status if 7.0 <= t < 9.9} == {H}
    assert {s for t, s, _ in status if 2.0 <= t < 5.9} == {R}
    assert {s for t, s, _ in status if 10.5 <= t < 12.0} == {R}
    t, y, ref = res.t - res.t[0], res.y[:, 0:2], res.ref[:, 0:2]
    lim = make_law(sc.controller, 0.002).reference.limits
    predicted = braking_distance(math.hypot(0.25, 0.1), lim)
    # braking starts when the reference slows (the timeout, on the controller's clock)
    v_ref = np.hypot(*np.gradient(ref, t, axis=0).T)
    k_stop = np.searchsorted(t, 9.9)
    k_out = np.searchsorted(t, 5.9) + int(np.argmax(v_ref[np.searchsorted(t, 5.9):]
                                                    < 0.99 * math.hypot(0.25, 0.1))) - 1
    print(f"braking starts at t = {t[k_out]:.3f} s (setpoints stop at 6 s, timeout 0.3 s)")
    # (the run samples the reference at plant time, a few periods from the law's clock, so
    # its moving part is extrapolated; the robot's travel is the measured figure)
    robot_travel = float(np.hypot(*(y[k_stop] - y[k_out])))
    stop_err = float(np.hypot(*(y[k_stop] - ref[k_stop])))
    print(f"braking computed {predicted:.4f} m, robot {robot_travel:.4f} m, "
          f"stopped {stop_err:.4f} m from the reference's rest point")
    assert robot_travel == pytest.approx(predicted, abs=0.02)
    assert stop_err < 0.02
    held = float(np.max(np.hypot(*(y[np.searchsorted(t, 8.0):k_stop] - y[k_stop]).T)))
    print(f"moved while holding {held:.4f} m")
    assert held < 0.02
    assert y[-1, 0] < y[k_stop, 0] - 0.2             # resumed along -x


@pytest.mark.slow
def test_a_target_point_over_the_bus_is_reached_and_held():
    from hil_bench.sim.operator import To

    sc = load_scenario(scenario_path("teleop"))
    x0, y0 = (float(v) for v in sc.reference.x0[:2])
    goal = (x0 + 0.8, y0 + 0.5)
    op = ScriptedOperator(lambda t: To(*goal, 0.25) if 1.0 <= t < 1.15 else None)
    res = run_hil(sc, duration_s=12.0, operator=op)
    assert res.final_state == "running" and res.fault_reason is None
    assert op.sent == 3                              # as `command drive --to` sends it
    t, y, ref = res.t - res.t[0], res.y[:, 0:2], res.ref[:, 0:2]
    at_goal = np.all(np.abs(ref - goal) < 1e-9, axis=1)
    k_arrive = int(np.argmax(at_goal))
    assert at_goal[k_arrive:].all() and t[k_arrive] < 8.0
    err = np.hypot(*(y - goal).T)
    k_settle = np.searchsorted(t, t[k_arrive] + 3.0)
    print(f"target reached by the reference at {t[k_arrive]:.2f} s; robot "
          f"{err[k_arrive]:.4f} m from it then, max {err[k_settle:].max():.4f} m from "
          f"{t[k_settle]:.2f} s to the end, {err[-1]:.4f} m at the end")
    assert err[k_settle:].max() < 0.02 and err[-1] < 0.01


def test_an_operator_file_is_read_into_a_script_and_bad_ones_are_refused(tmp_path):
    from firmware_py.config.typed import ConfigError
    from hil_bench.hil.operator import load_operator_script
    from hil_bench.sim.operator import To

    good = tmp_path / "op.csv"
    good.write_text("# drive, stop, go\nt,kind,x,y,speed\n1.0,velocity,0.2,0.1,\n"
                    "3.0,stop,0,0,\n4.0,target,0.5,-0.5,0.3\n")
    s = load_operator_script(good)
    assert s(0.5) is None and s(1.0) == (0.2, 0.1) and s(2.99) == (0.2, 0.1)
    assert s(3.5) is None
    assert [s(4.0 + 0.05 * k) for k in range(4)] == [To(0.5, -0.5, 0.3)] * 3 + [None]
    for text, why in [("t,kind,x\n1,velocity,0\n", "header"),
                      ("t,kind,x,y\n1,fly,0,0\n", ":2: expected"),
                      ("t,kind,x,y\n1,velocity,a,0\n", ":2: not a number"),
                      ("t,kind,x,y\n2,stop,0,0\n1,stop,0,0\n", ":3: t must increase"),
                      ("t,kind,x,y,speed\n1,target,0,0,-1\n", ":2: t >= 0"),
                      ("t,kind,x,y\n", "no commands")]:
        bad = tmp_path / "bad.csv"
        bad.write_text(text)
        with pytest.raises(ConfigError, match=why):
            load_operator_script(bad)


@pytest.mark.slow
def test_hil_bench_demo_with_the_shipped_operator(tmp_path, capsys):
    import json

    from hil_bench.cli.main import main as bench_main

    out = tmp_path / "demo"
    csv = scenario_path("teleop").with_name("teleop_operator.csv")
    assert bench_main(["demo", "--config", str(scenario_path("teleop")), "--operator",
                       str(csv), "--duration", "16", "--out", str(out)]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["completed"] and m["fault_reason"] is None
    assert m["operator"]["frames_sent"] == 80 + 40 + 3     # 4 s + 2 s at 20 Hz, 3 targets
    assert bench_main(["demo", "--operator", str(csv), "--duration", "1",
                       "--out", str(tmp_path / "x")]) == 2     # the circle: refused
    assert "kind = \"setpoint\"" in capsys.readouterr().err
