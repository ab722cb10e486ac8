"""The report of a campaign folder: ``report.md``, ``summary.json`` and PNG figures.

Per law variant the pass rate with its 95 % Clopper-Pearson interval; per stratum (each
categorical input applied in the run mode, e.g. the injected fault kind); the error
distributions; each input against the metric with pass/fail colouring; Spearman rank
correlations; the 10 worst runs, each with the command that reruns it alone; the adaptive
law paired with each other variant (``nonadaptive``, ``integral``, ``adaptive_integral``) on
the same draws (``summary.json`` ``"comparisons"``, keyed by the other variant; ``"paired"``
is the one against ``nonadaptive``, as before), and the adaptive law with integral action
likewise (``"comparisons_adaptive_integral"``), and with the learnt frequency as well
(``"comparisons_adaptive_integral_learnt"``).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from hil_bench.campaign import stats
from hil_bench.campaign.feasibility import summarize_feasibility
from hil_bench.campaign.run import input_column
from hil_bench.campaign.spec import CampaignSpec
from hil_bench.campaign.store import Store

__all__ = ["summarize", "write_report", "rerun_command", "BASELINE_LABELS"]

#: how the report names a law variant
BASELINE_LABELS = {"adaptive": "adaptive", "nonadaptive": "non-adaptive",
                   "integral": "non-adaptive with integral action",
                   "adaptive_integral": "adaptive with integral action",
                   "adaptive_integral_learnt":
                       "adaptive with integral action and learnt frequency"}
#: summary.json keys of the paired comparisons, per law variant compared with the others
COMPARISON_KEYS = {"adaptive": "comparisons", "adaptive_integral": "comparisons_adaptive_integral",
                   "adaptive_integral_learnt": "comparisons_adaptive_integral_learnt"}


def _label(law: str) -> str:
    return BASELINE_LABELS.get(law, law)


def rerun_command(spec: CampaignSpec, out: str | Path, index: int) -> str:
    """The one command that reruns ``index`` alone and writes its figures."""
    path = spec.path or spec.campaign.name
    mode = f" --mode {spec.campaign.mode}" if spec.campaign.mode != _file_mode(spec) else ""
    mode += "".join(f" --without {k}" for k in spec.disabled)
    return (f"hil-bench campaign --spec {path}{mode} --rerun {index} "
            f"--out {Path(out) / f'rerun-{index}'}")


def _file_mode(spec: CampaignSpec) -> str:
    import tomllib

    return tomllib.loads(spec.text)["campaign"].get("mode", "offline")


def _numeric_inputs(spec: CampaignSpec) -> list[tuple[str, str]]:
    mode = spec.campaign.mode
    return [(input_column(i.key), i.label) for i in spec.inputs
            if not i.categorical and mode in i.modes]


def _strata_columns(spec: CampaignSpec) -> list[tuple[str, str]]:
    mode = spec.campaign.mode
    cols = []
    for i in spec.inputs:
        if i.categorical and mode in i.modes:
            cols.append(("fault_applied" if i.key == "fault" else input_column(i.key), i.label))
    return cols


def summarize(spec: CampaignSpec, rows: list[dict[str, Any]], out: str | Path
              ) -> dict[str, Any]:
    """Everything ``summary.json`` holds (module docstring)."""
    laws = [law for law in spec.campaign.laws if any(r["law"] == law for r in rows)]
    by_law = {law: [r for r in rows if r["law"] == law] for law in laws}
    numeric = _numeric_inputs(spec)
    s: dict[str, Any] = {
        "campaign": spec.campaign.name, "mode": spec.campaign.mode, "spec_digest": spec.digest,
        "seed": spec.campaign.seed, "design": spec.campaign.design, "runs": len(rows),
        "runs_planned": spec.n_runs, "errors": sum(bool(r["error"]) for r in rows),
        "criteria": dict(spec.criteria.__dict__),
        "laws": {law: stats.pass_rate(rs) for law, rs in by_law.items()},
        "strata": {law: {label: stats.strata(rs, col) for col, label in _strata_columns(spec)}
                   for law, rs in by_law.items()},
        "metric_quantiles": {law: _quantiles(rs) for law, rs in by_law.items()},
        "sensitivity": {law: {label: v for (_, label), v in zip(
            numeric, stats.sensitivity(rs, [c for c, _ in numeric]).values(), strict=True)}
            for law, rs in by_law.items()},
        "worst": {law: [{"index": r["index"], "draw": r["draw"], "law": r["law"],
                         "rms_e_tail": r["rms_e_tail"], "completed": r["completed"],
                         "reason": r["reason"], "error": r["error"],
                         "command": rerun_command(spec, out, r["index"])}
                        for r in stats.worst(rs)] for law, rs in by_law.items()},
    }
    for a, key in COMPARISON_KEYS.items():
        if a in by_law:
            s[key] = {b: stats.paired(rows, a, b) for b in laws if b != a}
    if "nonadaptive" in s.get("comparisons", {}):
        s["paired"] = s["comparisons"]["nonadaptive"]
    feas = summarize_feasibility(spec, rows) if rows else None
    if feas is not None:
        s["feasibility"] = feas
    return s


def _quantiles(rows: list[dict[str, Any]]) -> dict[str, float]:
    v = np.array([r["rms_e_tail"] for r in rows], dtype=float)
    v = v[np.isfinite(v)]
    if not v.size:
        return {}
    q = np.quantile(v, [0.05, 0.5, 0.95, 1.0])
    return {"p05": float(q[0]), "p50": float(q[1]), "p95": float(q[2]), "max": float(q[3])}


def _figures(spec: CampaignSpec, rows: list[dict[str, Any]], summary: dict[str, Any],
             out: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = []
    limit = spec.criteria.rms_e_tail_max
    laws = list(summary["laws"])
    fig, ax = plt.subplots(figsize=(7, 4))
    for law in laws:
        v = np.array([r["rms_e_tail"] for r in rows if r["law"] == law], dtype=float)
        v = v[np.isfinite(v) & (v > 0)]
        if v.size:
            bins = np.logspace(np.log10(v.min()), np.log10(v.max()) + 1e-9, 40)
            ax.hist(v * 1e3, bins=bins * 1e3, alpha=0.6, label=f"{law} ({v.size} runs)")
    if limit:
        ax.axvline(limit * 1e3, color="k", ls="--", label="criterion")
    ax.set(xscale="log", xlabel="rms position error, last quarter [mm]", ylabel="runs",
           title="Error distribution")
    ax.legend()
    names.append(save_figure(fig, out / "error_distribution.png"))

    numeric = _numeric_inputs(spec)
    if numeric:
        ncol = 4
        nrow = math.ceil(len(numeric) / ncol)
        fig, axes = plt.subplots(nrow, ncol, figsize=(3.2 * ncol, 2.6 * nrow), squeeze=False)
        law = laws[0]
        sub = [r for r in rows if r["law"] == law]
        y = np.array([r["rms_e_tail"] for r in sub], dtype=float) * 1e3
        ok = np.array([bool(r["passed"]) for r in sub])
        for ax, (col, label) in zip(axes.flat, numeric, strict=False):
            x = np.array([r[col] for r in sub], dtype=float)
            ax.scatter(x[ok], y[ok], s=6, c="tab:green", label="pass")
            ax.scatter(x[~ok], y[~ok], s=6, c="tab:red", label="fail")
            if limit:
                ax.axhline(limit * 1e3, color="k", ls="--", lw=0.8)
            ax.set(xlabel=label, ylabel="rms e tail [mm]", yscale="log")
        for ax in list(axes.flat)[len(numeric):]:
            ax.axis("off")
        axes.flat[0].legend(fontsize=7)
        fig.suptitle(f"Inputs against the metric, {law} law (pass/fail)")
        names.append(save_figure(fig, out / "inputs_vs_metric.png"))

        fig, ax = plt.subplots(figsize=(7, 0.35 * len(numeric) + 1.5))
        ypos = np.arange(len(numeric))
        for j, law in enumerate(laws):
            rho = [summary["sensitivity"][law][label]["rho_metric"] for _, label in numeric]
            ax.barh(ypos + 0.4 * j, np.nan_to_num(rho), height=0.4, label=law)
        ax.set_yticks(ypos + 0.2, [label for _, label in numeric], fontsize=8)
        ax.axvline(0, color="k", lw=0.8)
        ax.set(xlabel="Spearman rank correlation with rms e tail", title="Sensitivity")
        ax.legend()
        names.append(save_figure(fig, out / "sensitivity.png"))

    if summary.get("comparisons"):
        by = {(r["draw"], r["law"]): r for r in rows}
        fig, ax = plt.subplots(figsize=(5, 5))
        finite_all = []
        for b in summary["comparisons"]:
            pairs = [(by[(d, "adaptive")]["rms_e_tail"], by[(d, b)]["rms_e_tail"])
                     for d, law in by if law == "adaptive" and (d, b) in by]
            a = np.array(pairs, dtype=float).reshape(-1, 2) * 1e3
            ax.scatter(a[:, 0], a[:, 1], s=6, label=_label(b))
            finite_all.append(a[np.isfinite(a).all(axis=1) & (a > 0).all(axis=1)])
        finite = np.concatenate(finite_all)
        if finite.size:
            lo, hi = finite.min(), finite.max()
            ax.plot([lo, hi], [lo, hi], "k--", lw=0.8, label="equal")
        if limit:
            ax.axvline(limit * 1e3, color="grey", lw=0.8)
            ax.axhline(limit * 1e3, color="grey", lw=0.8)
        ylabel = (f"{_label(next(iter(summary['comparisons'])))} rms e tail [mm]"
                  if len(summary["comparisons"]) == 1 else "baseline rms e tail [mm]")
        ax.set(xscale="log", yscale="log", xlabel="adaptive rms e tail [mm]",
               ylabel=ylabel, title="Paired on the same draws")
        ax.legend(fontsize=8)
        names.append(save_figure(fig, out / "paired.png"))
    plt.close("all")
    return names


def save_figure(fig: Any, path: Path) -> str:
    """Lay out and write ``fig`` to ``path`` (100 dpi); its file name, for the report."""
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return path.name


def _pct(s: dict[str, Any]) -> str:
    lo, hi = s["ci95"]
    return (f"{s['passed']}/{s['n']} = {100 * s['rate']:.1f} % "
            f"[{100 * lo:.1f}, {100 * hi:.1f}]")


def _markdown(spec: CampaignSpec, s: dict[str, Any], figures: list[str]) -> str:
    c = spec.criteria
    crit = [f"completed: {c.require_completed}"]
    crit += [f"{k} <= {v:g}" for k, v in (("rms_e_tail", c.rms_e_tail_max),
                                          ("max_abs_e_tail", c.max_abs_e_tail_max),
                                          ("max |q|", c.max_abs_q_max)) if v is not None]
    lines = [f"# Campaign `{s['campaign']}` ({s['mode']})", "",
             f"{s['runs']} of {s['runs_planned']} runs stored, design {s['design']}, root seed "
             f"{s['seed']}, spec digest {s['spec_digest']}; {s['errors']} runs raised.", "",
             "Pass criteria: " + ", ".join(crit) + (
                 "; a run with an injected fault also passes by a safe stop."
                 if any(i.key == "fault" and spec.campaign.mode in i.modes
                        for i in spec.inputs) else "."), "",
             "## Pass rate per law (95 % Clopper-Pearson)", "", "| law | passed | |",
             "| --- | --- | --- |"]
    for law, r in s["laws"].items():
        q = s["metric_quantiles"].get(law, {})
        med = f"median rms e tail {1e3 * q['p50']:.1f} mm, p95 {1e3 * q['p95']:.1f} mm" \
            if q else ""
        lines.append(f"| {law} | {_pct(r)} | {med} |")
    for law, by_col in s["strata"].items():
        for label, st in by_col.items():
            lines += ["", f"### {law}: per {label}", "", "| stratum | passed |", "| --- | --- |"]
            lines += [f"| {v} | {_pct(r)} |" for v, r in st.items()]
    lines += _feasibility_md(s.get("feasibility"))
    for a, key in COMPARISON_KEYS.items():
        aname = _label(a)
        for b, p in s.get(key, {}).items():
            name = _label(b)
            lines += ["", f"## {aname.capitalize()} against {name} on the same draws", "",
                      f"{p['pairs']} pairs: both pass {p['both_pass']}, only {aname} "
                      f"{p['only_a']}, only {name} {p['only_b']}, neither {p['neither']} "
                      f"(exact McNemar p = {p['mcnemar_p']:.3g}); {name} / {aname} rms e "
                      f"tail, median {p['median_ratio_b_over_a']:.2f}; {aname} smaller in "
                      f"{100 * p['a_better_share']:.1f} % of the draws."]
    lines += ["", "## Sensitivity (Spearman rank correlation)", "",
              "| input | " + " | ".join(f"{law}: with rms e tail | {law}: with pass"
                                         for law in s["sensitivity"]) + " |",
              "| --- |" + " --- | --- |" * len(s["sensitivity"])]
    labels = next(iter(s["sensitivity"].values()), {})
    for label in labels:
        cells = []
        for law in s["sensitivity"]:
            v = s["sensitivity"][law][label]
            cells += [f"{v['rho_metric']:+.2f}", f"{v['rho_pass']:+.2f}"]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    for law, worst in s["worst"].items():
        lines += _worst_table(law, worst)
    lines += [""] + [f"![{f}]({f})" for f in figures] + [""]
    return "\n".join(lines)


def _feasibility_md(f: dict[str, Any] | None) -> list[str]:
    if f is None:
        return []
    lines = ["", "## What physics forbids (feasibility per draw)", "",
             f"{len(f['excluded'])} of {f['draws']} draws need more tilt, drive torque or "
             "friction than the robot has to stay within the RMS criterion (linear, "
             "worst-phase estimate, hil_bench/campaign/feasibility.py; largest authority "
             f"ratio {f['authority_max']:.2f}). Pass rate over the admitted draws only:", "",
             "| law | passed (admitted draws) |", "| --- | --- |"]
    lines += [f"| {law} | {_pct(r)} |" for law, r in f["laws"].items()]
    if f["excluded"]:
        lines += ["", "| excluded draw | authority | binds | tilt need [rad] | torque need "
                  "[N m] | friction ratio |", "| --- | --- | --- | --- | --- | --- |"]
        lines += [f"| {x['draw']} | {x['authority']:.2f} | {x['binds']} | "
                  f"{x['tilt_need']:.3g} | {x['tau_need']:.3g} | {x['friction_ratio']:.2f} |"
                  for x in f["excluded"]]
    return lines


def _worst_table(law: str, worst: list[dict[str, Any]]) -> list[str]:
    lines = ["", f"## The 10 worst runs of the {law} law", "",
             "| index | rms e tail | outcome | rerun |", "| --- | --- | --- | --- |"]
    for w in worst:
        e = w["rms_e_tail"]
        out = w["error"] or w["reason"]
        lines.append(f"| {w['index']} | "
                     f"{'-' if not math.isfinite(e) else f'{1e3 * e:.1f} mm'} | "
                     f"{out[:80]} | `{w['command']}` |")
    return lines


def write_report(spec: CampaignSpec, out: str | Path) -> dict[str, Any]:
    """Write the report of the store ``out``; return the summary."""
    out = Path(out)
    rows = Store(out).rows()
    s = summarize(spec, rows, out)
    figures = _figures(spec, rows, s, out) if rows else []
    s["figures"] = figures
    tmp = out / "summary.json.tmp"
    tmp.write_text(json.dumps(s, indent=2, default=_nan_safe) + "\n")
    os.replace(tmp, out / "summary.json")
    (out / "report.md").write_text(_markdown(spec, s, figures))
    return s


def _nan_safe(v: Any) -> Any:
    return str(v)
