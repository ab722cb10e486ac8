"""``hil-bench demo``: the closed loop over CAN in one command, with a report folder.

Runs the scenario (the embedded default unless given) with the controller and the
emulator on python-can's virtual bus (lock-step unless asked for real time), records
the bus, runs the offline simulation of the same scenario for comparison and writes
``metrics.json``, PNG figures, ``trace.log`` and ``run.mcap`` (the trace with the
controller's estimate, the emulator's true state and the reference, for Foxglove:
docs/foxglove.md) into the output folder.
"""

from __future__ import annotations

import dataclasses
import json
import logging
from pathlib import Path
from typing import Any

import numpy as np

from can_protocol.recording import open_recorder
from firmware_py.config.typed import ConfigError
from hil_bench.hil.auth import throwaway_auth
from hil_bench.hil.operator import ScriptedOperator, load_operator_script
from hil_bench.hil.run import HilResult, run_hil
from hil_bench.hil.setup import default_scenario
from hil_bench.scenario import Scenario
from hil_bench.sim import simulate_scenario

__all__ = ["run_demo", "metrics"]

log = logging.getLogger(__name__)


def metrics(res: HilResult, sim: Any | None, scenario: Scenario) -> dict[str, Any]:
    """Headline numbers of a HIL run (position errors in m over the last quarter)."""
    n = res.t.size
    tail = res.t >= 0.75 * res.t[-1] if n else np.zeros(0, bool)
    err = res.pos_err
    est = np.hypot(res.meas[:, 0] - res.y[:, 0], res.meas[:, 1] - res.y[:, 1]) if n else err
    out: dict[str, Any] = {
        "scenario": scenario.scenario.name,
        "law": scenario.law.kind,
        "adaptive": bool(scenario.law.adaptive),
        "mode": res.mode,
        "rate_hz": float(1.0 / (scenario.runtime.period_s if scenario.runtime else 0.002)),
        "duration_s": float(res.t[-1]) if n else 0.0,
        "completed": res.final_state == "running",
        "final_state": res.final_state,
        "fault_reason": res.fault_reason,
        "max_abs_e_tail": float(err[tail].max()) if n else None,
        "rms_e_tail": float(np.sqrt(np.mean(err[tail] ** 2))) if n else None,
        "max_abs_e": float(err.max()) if n else None,
        "max_abs_tau": float(np.abs(res.tau_cmd).max()) if n else 0.0,
        "estimator_position_error_max": float(est.max()) if n else None,
        # what a tape measure between marks at the start and end positions would read:
        # the input of `firmware-py calibrate-radius` (scenarios/radius_roll.toml)
        "true_displacement_m": float(np.hypot(*(res.y[-1, 0:2] - res.y[0, 0:2]))) if n
        else None,
        "control_periods": res.steps,
        "wall_s": res.wall_s,
        "realtime_factor": res.realtime_factor,
        "realtime_factor_cpu": res.realtime_factor_cpu,
    }
    if res.mode == "realtime" and res.loop is not None:
        loop = res.loop   # the controller loop's last window (firmware_py.runtime.stats)
        out["loop"] = {k: getattr(loop, k) for k in (
            "ticks", "overruns", "missed", "pauses", "jitter_p50_us", "jitter_p99_us",
            "jitter_max_us", "compute_p50_us", "compute_p99_us", "compute_max_us",
            "cpu_p50_us", "cpu_mean_us")}
    if res.fix_status is not None:
        out["localizer"] = _localizer_metrics(res, est)
    if sim is not None:
        out["offline_sim"] = {k: v for k, v in sim.metrics().items()}
        if n and sim.t.size:
            idx = np.clip(np.searchsorted(res.t, sim.t - 1e-9), 0, n - 1)
            dev = np.hypot(res.y[idx, 0] - sim.plant[:, 0], res.y[idx, 1] - sim.plant[:, 1])
            out["max_position_deviation_from_sim"] = float(dev.max())
        sim_rms = out["offline_sim"].get("rms_e_tail")
        if n and sim_rms:
            # the estimator's cost to the loop: the law fed by the EKF over the bus versus
            # fed by the true state offline (the goal: within 2x)
            out["rms_e_tail_ratio_vs_true_state"] = float(out["rms_e_tail"] / sim_rms)
    return out


def _localizer_metrics(res: HilResult, est: np.ndarray) -> dict[str, Any]:
    """The fix stream and its fusion: counters, the estimate's error against the truth."""
    st = res.fix_status
    n = res.t.size
    tail = res.t >= 0.75 * res.t[-1] if n else np.zeros(0, bool)
    errs = np.array([f[2] for f in res.fixes if not f[3]])
    return {
        "fixes_sent": len(res.fixes), "outliers_sent": sum(1 for f in res.fixes if f[3]),
        "accepted": st.accepted, "rejected_gate": st.rejected_gate, "late": st.late,
        "invalid": st.invalid, "reacquired": st.reacquired, "degraded_at_end": st.degraded,
        "radius_scale": st.radius_scale, "radius_scale_std": st.radius_scale_std,
        "fix_error_rms_m": float(np.sqrt(np.mean(errs**2))) if errs.size else None,
        "estimate_error_rms_tail_m": float(np.sqrt(np.mean(est[tail] ** 2))) if n else None,
        "estimate_error_max_after_3s_m": (float(est[res.t >= 3.0].max())
                                          if n and res.t[-1] >= 3.0 else None),
        # what a localizer run is judged by: a start error corrected within 3 s, the true
        # error <= 2 cm from then on
        "true_error_at_3s_m": (float(res.pos_err[np.searchsorted(res.t, 3.0)])
                               if n and res.t[-1] >= 3.0 else None),
        "true_error_max_after_3s_m": (float(res.pos_err[res.t >= 3.0].max())
                                      if n and res.t[-1] >= 3.0 else None),
    }


def _localizer_figure(res: HilResult, out: Path) -> str:
    import matplotlib.pyplot as plt

    est = np.hypot(res.meas[:, 0] - res.y[:, 0], res.meas[:, 1] - res.y[:, 1])
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    axes[0].semilogy(res.t, np.maximum(res.pos_err, 1e-5) * 1e3, label="true tracking error")
    axes[0].semilogy(res.t, np.maximum(est, 1e-5) * 1e3, label="estimate's error (vs truth)")
    axes[0].set(ylabel="[mm]", title="Position: tracking and estimation errors")
    axes[0].legend()
    tc = np.array([f[0] for f in res.fixes]) - res.t_release
    fe = np.array([f[2] for f in res.fixes]) * 1e3
    bad = np.array([f[3] for f in res.fixes], dtype=bool)
    st = res.fix_status
    if tc.size:
        axes[1].plot(tc[~bad], fe[~bad], ".", ms=2, label="fix error")
        axes[1].plot(tc[bad], fe[bad], "rx", label="outliers")
    axes[1].set(xlabel="t [s]", ylabel="|fix - truth| [mm]",
                title=f"Fix stream: {len(res.fixes)} sent, {st.accepted} accepted, "
                      f"{st.rejected_gate} rejected, {st.late} late")
    axes[1].legend()
    return _save(fig, out / "localizer.png")


def _figures(res: HilResult, sim: Any | None, out: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = []
    fig, ax = plt.subplots(figsize=(6, 6))
    ax.plot(res.ref[:, 0], res.ref[:, 1], "k--", label="reference")
    ax.plot(res.y[:, 0], res.y[:, 1], label="robot (true)")
    ax.plot(res.meas[:, 0], res.meas[:, 1], ":", label="controller's estimate")
    if sim is not None:
        ax.plot(sim.plant[:, 0], sim.plant[:, 1], alpha=0.6, label="offline simulation")
    ax.set(xlabel="u_b [m]", ylabel="v_b [m]", title="Path on the plane", aspect="equal")
    ax.legend()
    names.append(_save(fig, out / "path.png"))

    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(res.t, res.pos_err * 1e3, label="HIL over CAN (true position)")
    seen = np.hypot(res.ref[:, 0] - res.meas[:, 0], res.ref[:, 1] - res.meas[:, 1])
    ax.plot(res.t, seen * 1e3, ":", label="HIL, as the controller sees it (its estimate)")
    if sim is not None:
        ax.plot(sim.t, sim.pos_err * 1e3, alpha=0.7, label="offline simulation")
    ax.set(xlabel="t [s]", ylabel="|e_pos| [mm]", title="Position tracking error")
    ax.legend()
    names.append(_save(fig, out / "position_error.png"))

    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for j, axj in enumerate(axes):
        axj.plot(res.t, res.tau_cmd[:, j], label="commanded")
        axj.plot(res.t, res.tau_applied[:, j], alpha=0.7, label="applied by the drive")
        axj.set(ylabel=f"tau{j + 1} [N m]")
        axj.legend()
    axes[-1].set(xlabel="t [s]")
    axes[0].set(title="Joint torques")
    names.append(_save(fig, out / "torques.png"))

    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    axes[0].plot(res.t, np.degrees(res.y[:, 9]), label="q1")
    axes[0].plot(res.t, np.degrees(res.y[:, 10]), label="q2")
    axes[0].set(ylabel="pendulum [deg]", title="Pendulum and estimator")
    axes[0].legend()
    w_err = np.linalg.norm(res.meas[:, 5:8] - res.y[:, 6:9], axis=1)
    axes[1].plot(res.t, w_err, label="|omega_est - omega|")
    axes[1].set(xlabel="t [s]", ylabel="[rad/s]")
    axes[1].legend()
    names.append(_save(fig, out / "pendulum_estimator.png"))
    if res.fix_status is not None:
        names.append(_localizer_figure(res, out))
    plt.close("all")
    return names


def _save(fig: Any, path: Path) -> str:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path.name


def run_demo(out: str | Path = "hil_demo", scenario: Scenario | None = None, *,
             realtime: bool = False, noise: bool = True, duration_s: float | None = None,
             seed: int = 1, with_sim: bool = True,
             operator: str | Path | None = None, foxglove: str | None = None,
             auth: bool = False) -> dict[str, Any]:
    """Run the demo and write the report folder ``out``; return the metrics. ``operator``:
    an operator CSV file (``hil_bench.hil.operator.load_operator_script``) sent over the bus
    to a ``[reference] kind = "setpoint"`` scenario (lock-step only); ``foxglove``:
    ``HOST:PORT`` where the bus of a real-time run is served live to Foxglove while it
    runs (:mod:`hil_bench.foxglove.live`); ``auth``: every node authenticates its frames
    under a throwaway key written to ``out/auth/`` (:func:`hil_bench.hil.auth.throwaway_auth`;
    a scenario's own ``[auth]`` table is used as it is)."""
    scenario = scenario or default_scenario()
    op = None
    if operator is not None:
        if scenario.reference.kind != "setpoint":
            raise ConfigError(f"--operator: the scenario's [reference] kind is "
                              f"{scenario.reference.kind!r}; setpoints need kind = \"setpoint\" "
                              "(e.g. hil_bench/scenarios/teleop.toml)")
        if realtime:
            raise ConfigError("--operator: a scripted operator runs in lock-step only")
        op = ScriptedOperator(load_operator_script(operator), getattr(scenario, "bus", None))
    live = None
    if foxglove is not None:
        from hil_bench.foxglove.live import Tee, live_figures, start_live

        if not realtime:
            raise ConfigError("--foxglove serves a real-time run: add --realtime")
        live = start_live(foxglove, scenario)
        log.info("serving the bus on ws://%s", foxglove)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    auth_cfg = getattr(scenario, "auth", None)
    if auth and (auth_cfg is None or not auth_cfg.enabled):
        auth_cfg = throwaway_auth(out / "auth")
    recorder = open_recorder(out / "trace.log")
    try:
        res = run_hil(scenario, duration_s=duration_s, noise=noise, seed=seed,
                      realtime=realtime, listener=recorder if live is None else
                      Tee(recorder, live), operator=op, auth=auth_cfg)
    finally:
        recorder.stop()
        if live is not None:
            live.stop()
    sim = simulate_scenario(scenario, duration_s=res.t[-1]) if with_sim and res.t.size else None
    m = metrics(res, sim, scenario)
    m["noise"] = noise
    m["auth"] = ({"enabled": True, "key_file": str(auth_cfg.key_file), **res.auth}
                 if res.auth else {"enabled": False})
    if live is not None:
        m["foxglove"] = live_figures(live, foxglove)
    if op is not None:
        m["operator"] = {"file": str(operator), "frames_sent": op.sent}
    drives = getattr(scenario, "drives", None)
    m["drives"] = drives.kind if drives is not None else "sphere"
    # a [drives] table names a family: the native profile on the same seed beside it
    if drives is not None and res.t.size:
        m.update(native_comparison(scenario, m, duration_s=res.t[-1], noise=noise, seed=seed))
    m["figures"] = _figures(res, sim, out)
    m["trace"] = "trace.log"
    m["mcap"] = write_run_mcap(res, scenario, out / "trace.log", out / "run.mcap").path.name
    (out / "metrics.json").write_text(json.dumps(m, indent=2, default=str) + "\n")
    (out / "report.md").write_text(_markdown(m))
    return m


def write_run_mcap(res: HilResult, scenario: Scenario, trace_path: Path, out: Path) -> Any:
    """The run's trace with its sampled estimate, true state and reference as MCAP.

    A sample at plant time t is taken after the tick at emulator time ``t + t_release``
    (plant time starts at the release). In lock-step that is the bus time, put on the
    bus's microsecond grid (the step frames' virtual time) so that a replay of the trace
    finds the same stamps; in real time the trace is on the wall clock and the emulator's
    time starts with its loop, which sends the first frames: the first frame's stamp is
    the offset (within a control period)."""
    from hil_bench.foxglove.export import RobotSamples, Setup, export_mcap, geometry_of
    from hil_bench.trace.readers import read_trace

    trace = read_trace(trace_path)
    t = res.t + res.t_release
    if res.mode == "realtime" and len(trace):
        t = t + float(trace.t[0])
    else:
        t = np.round(t * 1e6) / 1e6
    samples = RobotSamples(t, estimate=res.meas, true=res.y, reference=res.ref[:, :2])
    setup = Setup(getattr(scenario, "bus", None), getattr(scenario, "drives", None),
                  geometry_of(scenario.model))
    return export_mcap(trace, out, setup=setup, samples=samples)


def native_comparison(scenario: Scenario, m: dict[str, Any], *, duration_s: float,
                      noise: bool, seed: int) -> dict[str, Any]:
    """The same scenario and seed with the native drives (``[drives]`` removed, its
    drives the ``[motors]`` table): its headline figures and the tracking-error ratio."""
    native = run_hil(dataclasses.replace(scenario, drives=None), duration_s=duration_s,
                     noise=noise, seed=seed)
    nm = metrics(native, None, scenario)
    keep = ("completed", "fault_reason", "rms_e_tail", "max_abs_e_tail", "max_abs_tau")
    ratio = (m["rms_e_tail"] / nm["rms_e_tail"] if m.get("rms_e_tail") and nm.get("rms_e_tail")
             else None)
    return {"native_profile": {k: nm[k] for k in keep}, "rms_e_tail_ratio_vs_native": ratio}


def _loop_rows(loop: dict[str, Any] | None) -> list[tuple[str, str]]:
    """A real-time run's controller loop (its last 2000 periods)."""
    if loop is None:
        return []
    return [("controller loop (last 2000 periods)",
             f"jitter p50/p99/max {loop['jitter_p50_us']:.0f}/{loop['jitter_p99_us']:.0f}/"
             f"{loop['jitter_max_us']:.0f} us, compute p50/p99 {loop['compute_p50_us']:.0f}/"
             f"{loop['compute_p99_us']:.0f} us, CPU per period p50 {loop['cpu_p50_us']:.0f} us; "
             f"{loop['overruns']} overruns, {loop['pauses']} pauses in {loop['ticks']} ticks")]


def _localizer_rows(loc: dict[str, Any] | None, mm: Any) -> list[tuple[str, str]]:
    if loc is None:
        return []
    return [
        ("position fixes", f"{loc['fixes_sent']} sent ({loc['outliers_sent']} outliers), "
                           f"{loc['accepted']} accepted, {loc['rejected_gate']} rejected, "
                           f"{loc['late']} late, degraded at the end: {loc['degraded_at_end']}"),
        ("fix error RMS (outliers excluded)", mm(loc["fix_error_rms_m"])),
        ("estimate's error vs truth, RMS last quarter / max after 3 s",
         f"{mm(loc['estimate_error_rms_tail_m'])} / {mm(loc['estimate_error_max_after_3s_m'])}"),
        ("true tracking error at 3 s / max after 3 s",
         f"{mm(loc['true_error_at_3s_m'])} / {mm(loc['true_error_max_after_3s_m'])}"),
        ("radius scale estimated", f"{loc['radius_scale']:.5f} +- {loc['radius_scale_std']:.5f}"),
    ]


def _markdown(m: dict[str, Any]) -> str:
    sim = m.get("offline_sim") or {}

    def mm(v: Any) -> str:
        return "-" if v is None else f"{v * 1e3:.1f} mm"

    rows = [
        ("scenario / law", f"{m['scenario']} / {m['law']} (adaptive: {m['adaptive']})"),
        ("mode, rate", f"{m['mode']}, {m['rate_hz']:.0f} Hz, sensor noise {m['noise']}"),
        ("simulated", f"{m['duration_s']:.1f} s, {m['control_periods']} control periods"),
        ("outcome", "completed" if m["completed"] else f"stopped: {m['fault_reason']}"),
        ("position error RMS, last quarter",
         f"{mm(m['rms_e_tail'])} (offline simulation {mm(sim.get('rms_e_tail'))})"),
        ("position error max, last quarter",
         f"{mm(m['max_abs_e_tail'])} (offline simulation {mm(sim.get('max_abs_e_tail'))})"),
        ("tracking error, EKF-fed over true-state-fed (RMS, last quarter)",
         "-" if m.get("rms_e_tail_ratio_vs_true_state") is None
         else f"{m['rms_e_tail_ratio_vs_true_state']:.2f}"),
        ("estimator position error, max", mm(m.get("estimator_position_error_max"))),
        ("drive family", m.get("drives", "sphere")),
        ("max position deviation from the offline run",
         mm(m.get("max_position_deviation_from_sim"))),
        ("max torque magnitude", f"{m['max_abs_tau']:.2f} N m"),
        *_localizer_rows(m.get("localizer"), mm),
        ("speed", f"{m['realtime_factor']:.1f}x real time (wall), "
                  f"{m['realtime_factor_cpu']:.1f}x per CPU second"),
        *_loop_rows(m.get("loop")),
    ]
    lines = ["# HIL demo report", "",
             "Controller (`firmware_py.runtime`) and plant emulator (`hil_bench.emulator`) "
             "closed over python-can's virtual bus; the offline simulation of the same "
             "scenario (`hil_bench.sim`, true state fed to the law) for comparison. The bus "
             "trace is `trace.log` (candump format); `run.mcap` opens in Foxglove with "
             "`hil_bench/foxglove/layout.json` (docs/foxglove.md).", "", "| | |", "| --- | --- |"]
    native = m.get("native_profile")
    if native is not None:
        rows.insert(5, ("native drive profile, same scenario and seed: position error RMS, "
                        "last quarter", f"{mm(native['rms_e_tail'])} (this run / native: "
                        f"{m['rms_e_tail_ratio_vs_native']:.3f})"))
    lines += [f"| {k} | {v} |" for k, v in rows]
    lines += [""] + [f"![{f}]({f})" for f in m["figures"]] + [""]
    return "\n".join(lines)
