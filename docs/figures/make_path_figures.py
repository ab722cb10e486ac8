"""Figures and numbers of docs/ball-robot.md, "Paths" (figure-eight and waypoints).

Usage::

    python docs/figures/make_path_figures.py [--out docs/figures] [--quick]

Writes ``paths_figure8.png``, ``paths_waypoints.png``, ``paths_basis.png`` and
``paths_metrics.json`` (every number the section quotes) into ``--out``: offline closed loop
with the true state (``hil_bench.sim``) on ``hil_bench/scenarios/{figure8,waypoints}.toml``,
adaptive and non-adaptive, and the basis choices measured for each path. ``--quick``
shortens the runs (smoke test only). The runs over the bus are ``hil-bench demo --config``.
``--setpoint`` (``paths_setpoint.png``), ``--target`` (``paths_target.png``) and
``--teleop-basis`` (numbers only) run the
scripted operator only, merging their numbers into ``paths_metrics.json``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from firmware_py.control.basis import BasisConfig  # noqa: E402
from hil_bench.scenario import load_scenario, scenario_path  # noqa: E402
from hil_bench.sim import build_law, simulate_scenario  # noqa: E402

HERE = Path(__file__).parent


def _with_basis(sc: Any, **basis: Any) -> Any:
    return dataclasses.replace(sc, law=dataclasses.replace(sc.law, basis=BasisConfig(**basis)))


def summary(sc: Any, res: Any) -> dict[str, Any]:
    """Tracking and limit figures of one run; waypoint figures when the path has them."""
    m = res.metrics()
    out = {k: (round(v, 5) if isinstance(v, float) else v) for k, v in m.items()}
    q = res.meas[:, 8:10]
    out["max_tilt_deg"] = round(float(np.degrees(np.arccos(np.cos(q[:, 0]) * np.cos(q[:, 1]))
                                                 .max())), 2)
    out["max_abs_q_deg"] = round(float(np.degrees(np.abs(q).max())), 2)
    names = list(res.diag_names)
    out["saturated_fraction"] = round(float((res.diag[:, names.index("saturated")] > 0).mean()),
                                      4)
    out["rms_e_all"] = round(float(np.sqrt(np.mean(res.pos_err ** 2))), 5)
    ref = build_law(sc).reference
    if sc.reference.kind == "waypoints":
        p = res.plant[:, 0:2]
        pts = np.array(ref.waypoints)
        miss = [float(np.min(np.hypot(p[:, 0] - x, p[:, 1] - y))) for x, y in pts]
        out["waypoint_miss_m"] = [round(v, 4) for v in miss]
        out["max_waypoint_miss_m"] = round(max(miss), 4)
        hold = res.t >= min(ref.t_end + 5.0, float(res.t[-1]))
        d_end = np.hypot(p[hold, 0] - pts[-1, 0], p[hold, 1] - pts[-1, 1])
        out["path_end_s"] = round(ref.t_end, 3)
        out["max_end_error_held_m"] = round(float(d_end.max()), 4)
        out["max_speed_held_m_s"] = round(float(np.max(np.hypot(
            sc.plant.params.R * res.meas[hold, 6], sc.plant.params.R * res.meas[hold, 5]))), 4)
    return out


def _profile_axes(ax: Any, ref: Any, t_end: float, lim: Any) -> None:
    ts = np.arange(0.0, t_end, 0.01)
    r = ref.sample(ts)
    ax.plot(ts, np.hypot(r[:, 5], r[:, 6]), label="speed [m/s]")
    ax.plot(ts, np.hypot(r[:, 10], r[:, 11]), label="acceleration [m/s^2]")
    ax.axhline(lim.acc, color="C1", ls=":", lw=0.8, label=f"acc. limit {lim.acc:.2f}")
    ax.set_xlabel("t [s]")
    ax.set_title("reference profile")
    ax.legend(fontsize=7)


def path_figure(sc: Any, runs: dict[str, Any], out: Path, title: str) -> None:
    """Path on the plane, reference profile, position error, pendulum tilt."""
    law = build_law(sc)
    ref, lim = law.reference, law.reference.limits
    res = runs["adaptive"]
    fig, axs = plt.subplots(2, 2, figsize=(11, 8.5))
    ax = axs[0, 0]
    ax.plot(res.ref[:, 0], res.ref[:, 1], "k--", lw=1, label="reference")
    for name, r in runs.items():
        ax.plot(r.plant[:, 0], r.plant[:, 1], lw=0.9, label=name)
    if ref.waypoints:
        w = np.array(ref.waypoints)
        ax.plot(w[:, 0], w[:, 1], "o", mfc="none", color="C3", label="waypoints")
    ax.set_aspect("equal")
    ax.set_xlabel("u_b [m]")
    ax.set_ylabel("v_b [m]")
    ax.set_title(title)
    ax.legend(fontsize=7)
    _profile_axes(axs[0, 1], ref, float(res.t[-1]), lim)
    ax = axs[1, 0]
    for name, r in runs.items():
        ax.semilogy(r.t, np.maximum(r.pos_err, 1e-5), lw=0.8, label=name)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|p_r - p| [m]")
    ax.set_title("position error (true state)")
    ax.legend(fontsize=7)
    ax = axs[1, 1]
    for name, r in runs.items():
        q = r.meas[:, 8:10]
        ax.plot(r.t, np.degrees(np.arccos(np.cos(q[:, 0]) * np.cos(q[:, 1]))), lw=0.8,
                label=name)
    ax.axhline(math.degrees(sc.law.gains.tilt_max), color="k", ls=":", lw=0.8,
               label="tilt_max")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("pendulum tilt [deg]")
    ax.set_title("pendulum tilt")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


BASES = {
    "figure8": [("fourier N=2 (default)", {"kind": "fourier", "order": 2}),
                ("fourier N=1", {"kind": "fourier", "order": 1}),
                ("fourier N=3", {"kind": "fourier", "order": 3}),
                ("fourier N=2, 20 s", {"kind": "fourier", "order": 2, "window_s": 20.0}),
                ("chebyshev N=4", {"kind": "chebyshev", "order": 4}),
                ("constant", {"kind": "chebyshev", "order": 0})],
    "waypoints": [("constant (default)", {"kind": "chebyshev", "order": 0}),
                  ("chebyshev N=2", {"kind": "chebyshev", "order": 2}),
                  ("fourier N=1", {"kind": "fourier", "order": 1}),
                  ("fourier N=1, 20 s", {"kind": "fourier", "order": 1, "window_s": 20.0})],
}


def hil_metrics(path: Path, duration_s: float | None) -> None:
    """The same scenarios over the bus (``hil_bench.hil.run.run_hil``: the controller's EKF
    with the calibrated radius, drives, sensor noise), true position against the path."""
    from hil_bench.hil.run import run_hil

    metrics = json.loads(path.read_text()) if path.exists() else {}
    for name in ("figure8", "waypoints"):
        sc = load_scenario(scenario_path(name))
        res = run_hil(sc, duration_s=duration_s)
        ref = build_law(sc).reference
        p = res.y[:, 0:2]
        r = ref.sample(res.t)
        err = np.hypot(r[:, 0] - p[:, 0], r[:, 1] - p[:, 1])
        tail = res.t >= res.t[-1] - 0.25 * (res.t[-1] - res.t[0])
        q = res.y[:, 9:11]
        out: dict[str, Any] = {
            "final_state": res.final_state, "fault_reason": res.fault_reason,
            "rms_e_tail": round(float(np.sqrt(np.mean(err[tail] ** 2))), 5),
            "rms_e_all": round(float(np.sqrt(np.mean(err ** 2))), 5),
            "max_abs_tau": round(float(np.abs(res.tau_cmd).max()), 4),
            "max_tilt_deg": round(float(np.degrees(np.arccos(np.cos(q[:, 0]) * np.cos(q[:, 1]))
                                                   .max())), 2),
            "max_abs_q_deg": round(float(np.degrees(np.abs(q).max())), 2)}
        if ref.waypoints:
            pts = np.array(ref.waypoints)
            miss = [float(np.min(np.hypot(p[:, 0] - x, p[:, 1] - y))) for x, y in pts]
            out["waypoint_miss_m"] = [round(v, 4) for v in miss]
            out["max_waypoint_miss_m"] = round(max(miss), 4)
            hold = res.t >= min(ref.t_end + 5.0, float(res.t[-1]))
            out["max_end_error_held_m"] = round(float(np.max(np.hypot(
                p[hold, 0] - pts[-1, 0], p[hold, 1] - pts[-1, 1]))), 4)
        metrics.setdefault(name, {})["hil"] = out
        print(name, "hil", json.dumps(out), flush=True)
    path.write_text(json.dumps(metrics, indent=1) + "\n")


def setpoint_metrics(out: Path) -> None:
    """Scripted operator (hil_bench.sim.operator): drive at ``v`` for 6 s, stop sending, the
    timeout (0.3 s) brakes to rest; travel after the timeout against the computed braking
    distance, then a new setpoint resumes. Waypoints scenario plant, true state."""
    from firmware_py.control.setpoint import braking_distance
    from hil_bench.sim.operator import run_setpoints

    path = out / "paths_metrics.json"
    metrics = json.loads(path.read_text()) if path.exists() else {}
    sc = load_scenario(scenario_path("waypoints"))
    rows = {}
    fig, axs = plt.subplots(1, 2, figsize=(11, 3.8))
    for v in (0.1, 0.3, 0.6):
        def script(t: float, v: float = v) -> tuple[float, float] | None:
            if t < 6.0:
                return v * 0.8, v * 0.6
            return (0.0, 0.15) if 10.0 <= t < 12.0 else None

        run = run_setpoints(sc, script, 14.0, timeout_s=0.3)
        k_out, k_stop = np.searchsorted(run.t, 6.3), np.searchsorted(run.t, 9.9)
        err = np.hypot(*(run.p - run.p_ref).T)
        rows[f"{v:g} m/s"] = {
            "braking_computed_m": round(braking_distance(v, run.limits), 4),
            "braking_reference_m": round(float(np.hypot(*(run.p_ref[k_stop]
                                                          - run.p_ref[k_out]))), 4),
            "braking_robot_m": round(float(np.hypot(*(run.p[k_stop] - run.p[k_out]))), 4),
            "state_at_9.9s": run.states[k_stop], "faults": run.faults,
            "max_err_holding_m": round(float(err[np.searchsorted(run.t, 8.0):k_stop].max()), 4),
            "resumed_m": round(float(run.p[-1, 1] - run.p[k_stop, 1]), 4),
            "max_abs_tau": round(float(np.abs(run.tau).max()), 3)}
        axs[0].plot(run.t, np.hypot(*run.v_ref.T), lw=0.9, label=f"reference, {v:g} m/s")
        axs[1].semilogy(run.t, np.maximum(err, 1e-5), lw=0.8, label=f"{v:g} m/s")
    axs[0].axvline(6.3, color="k", ls=":", lw=0.8)
    axs[0].set_xlabel("t [s] (setpoints stop at 6 s, timeout 0.3 s, resume at 10 s)")
    axs[0].set_ylabel("reference speed [m/s]")
    axs[0].legend(fontsize=7)
    axs[1].set_xlabel("t [s]")
    axs[1].set_ylabel("|p_r - p| [m]")
    axs[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "paths_setpoint.png", dpi=110)
    plt.close(fig)
    metrics["setpoint"] = rows
    print("setpoint", json.dumps(rows), flush=True)
    path.write_text(json.dumps(metrics, indent=1) + "\n")


#: a joystick session (s, vx, vy): segments of a few seconds in changing directions and
#: speeds, two pauses where the setpoints stop (the timeout brakes to rest and holds)
TELEOP_SESSION = ((0.0, 0.20, 0.00), (4.0, 0.25, 0.15), (8.5, 0.00, 0.30), (12.0, None, None),
                  (16.0, -0.20, 0.10), (21.0, -0.10, -0.25), (26.5, 0.30, -0.05),
                  (31.0, None, None), (36.0, 0.15, 0.15), (41.0, -0.25, 0.00),
                  (46.0, None, None))
TELEOP_BASES = [("constant (default)", {"kind": "chebyshev", "order": 0}),
                ("fourier N=1, 20 s", {"kind": "fourier", "order": 1, "window_s": 20.0}),
                ("fourier N=2, 20 s", {"kind": "fourier", "order": 2, "window_s": 20.0}),
                ("chebyshev N=2, 60 s", {"kind": "chebyshev", "order": 2, "window_s": 60.0})]


def teleop_basis_metrics(out: Path, duration_s: float = 60.0) -> None:
    """The adaptive basis on a teleop session (:data:`TELEOP_SESSION`, teleop scenario's
    plant, true state): tracking error while driving and while holding, per basis."""
    from firmware_py.control.setpoint import HOLDING
    from hil_bench.sim.operator import run_setpoints

    def script(t: float) -> tuple[float, float] | None:
        vx = vy = None
        for start, a, b in TELEOP_SESSION:
            if t >= start:
                vx, vy = a, b
        return None if vx is None else (vx, vy)

    path = out / "paths_metrics.json"
    metrics = json.loads(path.read_text()) if path.exists() else {}
    sc = load_scenario(scenario_path("teleop"))
    rows = {}
    for lab, b in TELEOP_BASES:
        run = run_setpoints(_with_basis(sc, **b), script, duration_s, timeout_s=0.3)
        err = np.hypot(*(run.p - run.p_ref).T)
        holding = np.array([state == HOLDING for state in run.states])
        settled = run.t >= 2.0
        rows[lab] = {
            "rms_e_driving_m": round(float(np.sqrt(np.mean(err[settled & ~holding] ** 2))), 4),
            "rms_e_holding_m": round(float(np.sqrt(np.mean(err[settled & holding] ** 2))), 4),
            "max_e_m": round(float(err[settled].max()), 4),
            "faults": run.faults, "max_abs_tau": round(float(np.abs(run.tau).max()), 3)}
        print("teleop basis", lab, json.dumps(rows[lab]), flush=True)
    metrics["teleop_basis"] = rows
    path.write_text(json.dumps(metrics, indent=1) + "\n")


def target_metrics(out: Path) -> None:
    """Scripted operator (hil_bench.sim.operator): drive at (0.25, 0.1) m/s, then at 2.5 s
    (still moving) one target point frame for (1.2, -0.6) m at 0.3 m/s: the reference brakes
    to rest, then plans to the point; a second one at 14 s for the start at the limit
    speed. Waypoints scenario plant, true state."""
    from hil_bench.sim.operator import To, run_setpoints

    path = out / "paths_metrics.json"
    metrics = json.loads(path.read_text()) if path.exists() else {}
    sc = load_scenario(scenario_path("waypoints"))
    x0, y0 = (float(v) for v in sc.reference.x0[:2])
    goals = [(x0 + 1.2, y0 - 0.6, 0.3, 2.5), (x0, y0, 0.0, 14.0)]

    def script(t: float) -> tuple[float, float] | To | None:
        if t < 2.5 - 1e-9:
            return 0.25, 0.1
        for gx, gy, speed, t_send in goals:
            if abs(t - t_send) < 1e-9:
                return To(gx, gy, speed)
        return None

    run = run_setpoints(sc, script, 26.0, timeout_s=0.3)
    t = run.t
    rows = {}
    fig, axs = plt.subplots(1, 3, figsize=(14, 3.9))
    axs[0].plot(run.p_ref[:, 0], run.p_ref[:, 1], "k--", lw=1, label="reference")
    axs[0].plot(run.p[:, 0], run.p[:, 1], lw=0.9, label="robot (adaptive)")
    for i, (gx, gy, speed, t_send) in enumerate(goals):
        axs[0].plot([gx], [gy], "x", ms=9, mew=2, color="C3",
                    label="target points" if i == 0 else None)
        t_next = goals[i + 1][3] if i + 1 < len(goals) else t[-1]
        at = np.all(run.p_ref == (gx, gy), axis=1) & (t >= t_send) & (t <= t_next)
        k = int(np.argmax(at))
        err = np.hypot(run.p[:, 0] - gx, run.p[:, 1] - gy)
        settle = (t >= t[k] + 2.0) & (t < t_next)
        rows[f"target {i + 1}"] = {
            "point_m": [round(gx, 3), round(gy, 3)], "speed_asked": speed,
            "sent_s": t_send, "reference_arrives_s": round(float(t[k]), 3),
            "robot_error_at_arrival_m": round(float(err[k]), 4),
            "max_error_from_2s_after_m": round(float(err[settle].max()), 4),
            "error_before_next_m": round(float(err[np.searchsorted(t, t_next) - 1]), 4),
            "peak_reference_speed": round(float(np.hypot(*run.v_ref[(t >= t_send)
                                                         & (t < t_next)].T).max()), 3)}
        axs[2].semilogy(t[(t >= t_send) & (t < t_next)],
                        np.maximum(err[(t >= t_send) & (t < t_next)], 1e-5), lw=0.8,
                        label=f"to target {i + 1}")
    rows["faults"] = run.faults
    rows["max_abs_tau"] = round(float(np.abs(run.tau).max()), 3)
    axs[0].set_xlabel("x [m]")
    axs[0].set_ylabel("y [m]")
    axs[0].set_aspect("equal")
    axs[0].legend(fontsize=7)
    axs[0].set_title("drive, then two target points")
    axs[1].plot(t, np.hypot(*run.v_ref.T), lw=0.9, label="reference speed [m/s]")
    for _, _, _, t_send in goals:
        axs[1].axvline(t_send, color="C3", ls=":", lw=0.8)
    axs[1].set_xlabel("t [s] (dotted: target point frames)")
    axs[1].legend(fontsize=7)
    axs[2].axhline(0.02, color="k", ls=":", lw=0.8)
    axs[2].set_xlabel("t [s]")
    axs[2].set_ylabel("robot to target point [m]")
    axs[2].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "paths_target.png", dpi=110)
    plt.close(fig)
    metrics["target"] = rows
    print("target", json.dumps(rows), flush=True)
    path.write_text(json.dumps(metrics, indent=1) + "\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=HERE)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--setpoint", action="store_true",
                    help="only the scripted-operator runs, merged into paths_metrics.json")
    ap.add_argument("--target", action="store_true",
                    help="only the target-point run, merged into paths_metrics.json")
    ap.add_argument("--teleop-basis", action="store_true",
                    help="only the basis study on a teleop session, merged into "
                         "paths_metrics.json")
    ap.add_argument("--hil", action="store_true",
                    help="only the runs over the bus (EKF-fed), merged into paths_metrics.json")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    if args.setpoint:
        setpoint_metrics(args.out)
        return
    if args.target:
        target_metrics(args.out)
        return
    if args.teleop_basis:
        teleop_basis_metrics(args.out)
        return
    if args.hil:
        hil_metrics(args.out / "paths_metrics.json", 12.0 if args.quick else None)
        return
    metrics: dict[str, Any] = {}
    for name, title in (("figure8", "figure-eight, 0.3 m/s peak"),
                        ("waypoints", "10 waypoints, 90-degree turns")):
        sc = load_scenario(scenario_path(name))
        T = 12.0 if args.quick else None
        runs = {lab: simulate_scenario(sc, adaptive=ad, duration_s=T)
                for lab, ad in (("adaptive", True), ("non-adaptive", False))}
        metrics[name] = {lab: summary(sc, r) for lab, r in runs.items()}
        law = build_law(sc)
        lim = law.reference.limits
        metrics[name]["limits"] = {"speed": lim.speed, "acc": round(lim.acc, 4),
                                   "jerk": round(lim.jerk, 4), "basis_window_s":
                                   round(law.bparam, 4)}
        path_figure(sc, runs, args.out / f"paths_{name}.png", title)
        study = {}
        for lab, b in BASES[name]:
            r = simulate_scenario(_with_basis(sc, **b), adaptive=True, duration_s=T)
            s = summary(_with_basis(sc, **b), r)
            study[lab] = {k: s[k] for k in ("rms_e_tail", "rms_e_all", "max_abs_e_tail")
                          if k in s}
            if "max_waypoint_miss_m" in s:
                study[lab]["max_waypoint_miss_m"] = s["max_waypoint_miss_m"]
        metrics[name]["basis"] = study
        print(name, json.dumps(metrics[name]["adaptive"]), flush=True)
    fig, axs = plt.subplots(1, 2, figsize=(11, 3.8))
    for ax, (name, key) in zip(axs, (("figure8", "rms_e_tail"), ("waypoints", "rms_e_all")),
                               strict=True):
        study = metrics[name]["basis"]
        labs = list(study)
        ax.barh(labs, [study[k][key] * 1e3 for k in labs])
        ax.set_xlabel(f"{key} [mm]")
        ax.set_title(f"{name}: adaptive, by basis")
    fig.tight_layout()
    fig.savefig(args.out / "paths_basis.png", dpi=110)
    plt.close(fig)
    (args.out / "paths_metrics.json").write_text(json.dumps(metrics, indent=1) + "\n")


if __name__ == "__main__":
    main()
