"""Write ``metrics.json``, the figures and ``report.md`` of a reproduction run."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from hil_bench.reproduce.figures import ablation_figure, scenario_figure
from hil_bench.reproduce.runner import UNKNOWN_FREQUENCY_KEYS, ScenarioRun

__all__ = ["write_metrics", "write_figures", "write_report", "claim_checks"]


def _f(x: Any, fmt: str = ".3g") -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    return format(x, fmt) if isinstance(x, float | int) else str(x)


def write_metrics(runs: list[ScenarioRun], path: Path) -> dict[str, Any]:
    data = {run.key: run.metrics() for run in runs}
    path.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
    return data


def write_figures(runs: list[ScenarioRun], out: Path) -> dict[str, dict[str, str]]:
    figs: dict[str, dict[str, str]] = {}
    for run in runs:
        figs[run.key] = {}
        for c, r in run.results.items():
            if r.t.size >= 2:
                figs[run.key][c] = scenario_figure(r, out, f"{run.key}_{c}").name
    return figs


def _ratio(m: dict[str, Any]) -> float:
    a, n = m["adaptive"]["max_abs_e_tail"], m["nonadaptive"]["max_abs_e_tail"]
    if a is None or n is None or not a > 0:
        return math.nan
    return n / a


def claim_checks(metrics: dict[str, Any]) -> list[tuple[str, bool | None, str]]:
    """The paper's and the project's claims that a reproduction can decide: (claim, holds,
    numbers)."""
    out: list[tuple[str, bool | None, str]] = []
    if "hoop" in metrics:
        m = metrics["hoop"]
        a = m["adaptive"]["max_abs_e_tail"]
        r = _ratio(m)
        ok = a is not None and a <= 2e-4 and r >= 20 and m["adaptive"]["completed"]
        out.append(("hoop: adaptive max_abs_e_tail <= 2e-4 m and >= 20x below non-adaptive",
                    ok, f"{_f(a)} m vs {_f(m['nonadaptive']['max_abs_e_tail'])} m ({r:.1f}x)"))
    if "hoop_robot" in metrics:
        m = metrics["hoop_robot"]
        r = _ratio(m)
        ok = m["adaptive"]["completed"] and m["nonadaptive"]["completed"] and r >= 3
        out.append(("hoop_robot: completed, adaptive tail error >= 3x below non-adaptive", ok,
                    f"{_f(m['adaptive']['max_abs_e_tail'])} m vs "
                    f"{_f(m['nonadaptive']['max_abs_e_tail'])} m ({r:.1f}x), "
                    f"{_f(m['adaptive']['duration_s'])} s"))
    out += _unknown_frequency_claims(metrics)
    if "ball_robot" in metrics:
        m = metrics["ball_robot"]
        a, n = m["adaptive"], m["nonadaptive"]
        if a["max_abs_e_tail"] is None:
            out.append(("ball_robot: completed, adaptive rms_e_tail <= 0.05 m and below "
                        "non-adaptive", None, a["reason"]))
        else:
            ok = a["completed"] and a["rms_e_tail"] <= 0.05 and a["rms_e_tail"] < n["rms_e_tail"]
            out.append(("ball_robot: completed, adaptive rms_e_tail <= 0.05 m and below "
                        "non-adaptive", ok, f"rms {_f(a['rms_e_tail'])} m vs "
                        f"{_f(n['rms_e_tail'])} m, completed {a['completed']}"))
    return out


UNKNOWN_VS_NONADAPTIVE = 4.0
UNKNOWN_VS_KNOWN = 1.3


def _unknown_frequency_claims(metrics: dict[str, Any]) -> list[tuple[str, bool | None, str]]:
    """The hoop robot with the frequency learnt: >= 4x below its non-adaptive law and within
    1.3x of ``hoop_robot`` (the frequency told); not decided without ``hoop_robot``."""
    out: list[tuple[str, bool | None, str]] = []
    known = metrics.get("hoop_robot", {}).get("adaptive", {})
    for key in UNKNOWN_FREQUENCY_KEYS:
        if key not in metrics:
            continue
        m = metrics[key]
        a = m["adaptive"]["max_abs_e_tail"]
        claim = (f"{key}: completed, adaptive tail error >= {UNKNOWN_VS_NONADAPTIVE:g}x below "
                 f"non-adaptive and within {UNKNOWN_VS_KNOWN:g}x of hoop_robot (frequency told)")
        if a is None:
            out.append((claim, None, m["adaptive"]["reason"]))
            continue
        r = _ratio(m)
        k = known.get("max_abs_e_tail")
        vs_known = a / k if k else math.nan
        done = m["adaptive"]["completed"] and m["nonadaptive"]["completed"]
        beats = bool(done and r >= UNKNOWN_VS_NONADAPTIVE)
        ok: bool | None
        if k is None:  # hoop_robot not run: the second half cannot be decided
            ok = None if beats else False
        else:
            ok = beats and bool(known.get("completed")) and vs_known <= UNKNOWN_VS_KNOWN
        out.append((claim, ok, f"{_f(a)} m vs {_f(m['nonadaptive']['max_abs_e_tail'])} m "
                    f"({r:.2f}x), vs {_f(k)} m told ({vs_known:.2f}x); final estimate "
                    f"{_f(m['adaptive'].get('w_hat_final'), '.4f')} rad/s"))
    return out


def _explain(key: str, m: dict[str, Any]) -> str:
    a, n = m["adaptive"], m["nonadaptive"]
    if a["max_abs_e_tail"] is None:
        return f"Not run: {a['reason']}."
    def run_text(name: str, x: dict[str, Any]) -> str:
        if x["completed"]:
            return (f"the {name} law completed {x['duration_s']:.4g} s with a tail error of "
                    f"{x['max_abs_e_tail']:.3g} m (max) / {x['rms_e_tail']:.3g} m (rms) and "
                    f"|tau| <= {x['max_abs_tau']:.3g} N m")
        return f"the {name} law was stopped: {x['reason']}"
    first = run_text("adaptive", a)
    base = f"{first[0].upper()}{first[1:]}; {run_text('non-adaptive', n)}."
    notes = {
        "hoop": " The law is evaluated at every stage of the RK4 integrator (continuous time), "
                "as in the paper. With the basis t^i the update dhat_i' = e_w t^i is an "
                "adaptation gain growing like t^4, which is why the error keeps shrinking "
                "late in the run while the pendulum keeps swinging (zero dynamics).",
        "hoop_sampled": " The same law sampled at 500 Hz with zero-order hold: the time-growing "
                        "gain of the t^i basis eventually exceeds what a sampled loop can "
                        "carry, and the adaptive loop diverges; the guard stops it before any "
                        "non-finite value. The non-adaptive law has no growing gain and stays "
                        "bounded.",
        "hoop_robot": " The robot variant: bounded Fourier basis, FAT also in step 1, "
                      "pendulum damping in the virtual control, sigma/projection, torque and "
                      "slew limits, anti-windup and a singularity guard (docs/control.md). "
                      "The non-adaptive counterpart is the same law with the parameters held "
                      "at zero. The Fourier basis carries the disturbance's fundamental "
                      "(10 rad/s): this is adaptive feedforward cancellation at a known "
                      "frequency; with a Chebyshev or a constant basis the gain over the "
                      "non-adaptive law disappears (ablation below). The true pendulum's hold "
                      "frequency (10.1 rad/s) sits on the disturbance's, which bounds what any "
                      "law with one torque can do here.",
        "hoop_robot_unknown": " The robot variant of hoop_robot with the disturbance's frequency "
                              "not told: the Fourier basis follows a SOGI frequency-locked loop "
                              "on the lumped disturbance of the Step-2 error dynamics, starting "
                              "at 6 rad/s (40 % below the true 10 rad/s); until the estimator's "
                              "guard reports convergence the basis stays at 6 rad/s "
                              "(docs/control.md).",
        "hoop_robot_noprior": " As hoop_robot_unknown, but from no prior: the estimate and the "
                              "fallback basis start at 16 rad/s, the middle of the estimator's "
                              "range 2-30 rad/s.",
        "ball_paper": " The paper's ball scenario as written, law at every RK4 stage. "
                      "K e(0) asks for a shell rate of hundreds of rad/s; the run leaves the "
                      "chart (|v_o| -> pi/2, where the law itself is undefined) or the guard "
                      "trips within seconds.",
        "ball_sampled": " The same at 500 Hz with zero-order hold.",
        "ball_robot": " The ball robot variant (tilt cascade) in the realistic scenario "
                      "(docs/ball-robot.md).",
    }
    return base + notes.get(key, "")


def _frequency_md(metrics: dict[str, Any]) -> list[str]:
    rows = [(k, m["adaptive"]) for k, m in metrics.items() if "w_hat_final" in m["adaptive"]]
    if not rows:
        return []
    lines = ["", "Learnt frequency (adaptive runs): the estimator's final estimate and basis "
             "frequency [rad/s], the time from which it stayed locked, the estimate over the "
             "tail.", "",
             "| scenario | final estimate | basis frequency | locked from [s] | tail mean | "
             "tail std |", "| --- | --- | --- | --- | --- | --- |"]
    for key, x in rows:
        lines.append(f"| {key} | {_f(x['w_hat_final'], '.4f')} | {_f(x['w_basis_final'], '.4f')}"
                     f" | {_f(x['lock_s'], '.1f')} | {_f(x['w_hat_tail_mean'], '.4f')} | "
                     f"{_f(x['w_hat_tail_std'], '.2g')} |")
    return lines


def _studies_md(studies: dict[str, Any], out: Path) -> list[str]:
    lines: list[str] = []
    rates = studies.get("rates")
    if rates:
        lines += ["## What the sampling rate costs", "",
                  "Tail max |e| [m] (last quarter of the run; `div` = stopped by the guard, "
                  "with the time). Plant RK4 at max(2 kHz, 2 x rate).", ""]
        hzs = list(next(iter(rates.values())).keys())
        lines.append("| law | controller | " + " | ".join(f"{h} Hz" for h in hzs) + " |")
        lines.append("| --- | --- | " + " | ".join("---" for _ in hzs) + " |")
        for label, row in rates.items():
            for c in ("adaptive", "nonadaptive"):
                cells = []
                for h in hzs:
                    x = row[h][c]
                    cells.append(_f(x["max_abs_e_tail"]) if x["completed"]
                                 else f"div {x['duration_s']:.1f} s")
                lines.append(f"| {label} | {c} | " + " | ".join(cells) + " |")
        lines.append("")
    abl = studies.get("ablation")
    if abl:
        fig = ablation_figure(abl, out / "hoop_robot_ablation.png",
                              "hoop robot: departures from the paper switched on in turn")
        lines += ["## Hoop robot: what each departure from the paper does", "",
                  f"Same plant as `hoop_robot`, 500 Hz, {studies.get('ablation_s', 0):g} s "
                  "per run.", "",
                  "| variant | controller | completed | tail max abs e [m] | tail rms e [m] | "
                  "tail max theta [deg] | max abs tau [N m] |",
                  "| --- | --- | --- | --- | --- | --- | --- |"]
        for label, v in abl.items():
            for c, x in v.items():
                lines.append(f"| {label} | {c} | {x['completed']} | {_f(x['max_abs_e_tail'])} |"
                             f" {_f(x['rms_e_tail'])} | {_f(x['max_theta_tail_deg'], '.1f')} | "
                             f"{_f(x['max_abs_tau'])} |")
        lines += ["", f"![ablation]({fig.name})", ""]
    sweep = studies.get("ball_inertia")
    if sweep:
        lines += ["## Ball paper scenario over the inertias the paper leaves open", "",
                  "Continuous time (law at every RK4 stage, 10 kHz), model = plant, the "
                  "paper's gains, disturbance and e(0). "
                  "Js as a multiple of the thin shell 2/3 m R^2, Jpc in kg m^2.", "",
                  "| inertias | controller | completed | duration [s] | tail max abs e [m] | "
                  "reason |",
                  "| --- | --- | --- | --- | --- | --- |"]
        for label, v in sweep.items():
            for c, x in v.items():
                lines.append(f"| {label} | {c} | {x['completed']} | "
                             f"{_f(x['duration_s'], '.4g')} | {_f(x['max_abs_e_tail'])} | "
                             f"{x['reason']} |")
        n_ok = sum(x["completed"] for v in sweep.values() for x in v.values())
        lines += ["", f"{n_ok} of {2 * len(sweep)} runs complete the 20 s.", ""]
    step = studies.get("ball_step")
    if step:
        lines += ["Is that converged? The paper's ball scenario (default inertias) at finer "
                  "integration steps:", "",
                  "| step | controller | completed | duration [s] | reason |",
                  "| --- | --- | --- | --- | --- |"]
        for label, v in step.items():
            for c, x in v.items():
                lines.append(f"| {label} | {c} | {x['completed']} | "
                             f"{_f(x['duration_s'], '.4g')} | {x['reason']} |")
        lines += ["", "Where the stop times move with the step, the closed loop is so "
                  "sensitive (shell rates of hundreds of rad/s, the pendulum thrown round) that "
                  "only the qualitative outcome is a result, not the exact time or the way it "
                  "ends; completions in the sweep above are to be read the same way.", ""]
    real = studies.get("ball_realistic")
    if real:
        lines += ["## The paper's ball law in the realistic scenario", "",
                  "The `ball_robot` scenario (plant mismatch, floor effects, small initial error) "
                  "with the paper's law, gains and t^i basis, no limits.", "",
                  "| law | controller | completed | duration [s] | tail rms e [m] | "
                  "max abs tau [N m] | reason |", "| --- | --- | --- | --- | --- | --- | --- |"]
        for label, v in real.items():
            for c, x in v.items():
                lines.append(f"| {label} | {c} | {x['completed']} | "
                             f"{_f(x['duration_s'], '.4g')} | {_f(x['rms_e_tail'])} | "
                             f"{_f(x['max_abs_tau'])} | {x['reason']} |")
        lines.append("")
    return lines


def write_report(runs: list[ScenarioRun], metrics: dict[str, Any],
                 figs: dict[str, dict[str, str]], studies: dict[str, Any], out: Path,
                 quick: bool) -> Path:
    lines = ["# Reproduction of Bai, Svinin, Yamamoto (IROS 2017)", ""]
    if quick:
        lines += ["**Quick mode: every run shortened; the numbers are a smoke test, not the "
                  "result.**", ""]
    lines += ["Position error e in metres; tail = last quarter of the simulated run. Modes: "
              "`continuous` = law evaluated at every RK4 stage (10 kHz), `sampled` = law at "
              "the control rate with zero-order hold, plant RK4 at 2 kHz.", "",
              "| scenario | controller | mode | completed | duration [s] | tail max abs e [m] |"
              " tail rms e [m] | max abs tau [N m] | reason |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for key, m in metrics.items():
        for c, x in m.items():
            lines.append(f"| {key} | {c} | {x.get('mode', '-')} | {x['completed']} | "
                         f"{_f(x['duration_s'], '.4g')} | {_f(x['max_abs_e_tail'])} | "
                         f"{_f(x['rms_e_tail'])} | {_f(x['max_abs_tau'])} | {x['reason']} |")
    lines += _frequency_md(metrics)
    lines += ["", "## Claims checked", ""]
    if quick:
        lines += ["(quick mode: shortened runs, the verdicts below are not meaningful)", ""]
    for claim, ok, nums in claim_checks(metrics):
        verdict = "not decided" if ok is None else ("holds" if ok else "DOES NOT hold")
        lines.append(f"- {claim}: **{verdict}** ({nums})")
    lines.append("")
    for run in runs:
        lines += [f"## {run.key}", "", _explain(run.key, metrics[run.key]), ""]
        for c, name in figs.get(run.key, {}).items():
            lines.append(f"![{run.key} {c}]({name})")
        lines.append("")
    lines += _studies_md(studies, out)
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path
