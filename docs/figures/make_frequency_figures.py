"""Figure and numbers of docs/control.md, "A basis whose frequency is learnt".

Usage::

    python docs/figures/make_frequency_figures.py [--out docs/figures] [--quick]

Writes ``frequency_estimator.png`` and ``frequency_metrics.json`` into ``--out``. Top: the
SOGI-FLL estimator (firmware_py.control.frequency) on its own, with the estimator settings of
``hil_bench/scenarios/hoop_robot_unknown.toml``, at 500 Hz: the error of the estimate and of
the basis frequency over time on a chirp, a frequency step, two simultaneous sinusoids and white
noise (where the guard keeps the basis at its fallback). Bottom: the closed loop of
``hoop_robot_unknown`` and ``hoop_robot_noprior`` (offline, true state): the estimate, the
basis frequency, and the tracking error beside ``hoop_robot`` (frequency told) and the
non-adaptive law. ``--sweep`` adds the sensitivity of ``hoop_robot_unknown`` (600 s each) to
the estimator's settings, its start and its input signal (``"sweep"`` in the JSON).
``--quick`` shortens the closed-loop runs to 60 s (smoke test only).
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

from firmware_py.control.frequency import FrequencyEstimator  # noqa: E402
from hil_bench.reproduce.runner import frequency_metrics  # noqa: E402
from hil_bench.scenario import load_scenario, scenario_path  # noqa: E402
from hil_bench.sim import simulate_scenario  # noqa: E402

HERE = Path(__file__).parent
DT = 0.002
ENVELOPE_S = 5.0


def _settle(t: np.ndarray, err: np.ndarray, tol: float, after: float = 0.0) -> float | None:
    """First time >= after from which |err| stays within tol."""
    sel = t >= after
    bad = np.nonzero(np.abs(err[sel]) > tol)[0]
    if bad.size == 0:
        return float(t[sel][0])
    return None if bad[-1] == sel.sum() - 1 else float(t[sel][bad[-1] + 1])


def estimator_cases() -> dict[str, dict[str, Any]]:
    """The estimator alone on the four test signals: histories and convergence numbers."""
    cfg = load_scenario(scenario_path("hoop_robot_unknown")).law.frequency
    t = np.arange(0.0, 60.0, DT)
    rate = 0.1
    w_step = np.where(t < 20.0, 8.0, 12.0)
    rng = np.random.default_rng(7)
    cases = {
        "chirp 5 -> 11 rad/s (0.1 rad/s^2)": (np.sin(5.0 * t + 0.5 * rate * t**2),
                                               5.0 + rate * t, 8.0),
        "step 8 -> 12 rad/s at 20 s": (0.5 * np.sin(np.cumsum(w_step) * DT), w_step, 8.0),
        "10 rad/s + 0.4 x 17 rad/s": (np.sin(10.0 * t) + 0.4 * np.sin(17.0 * t + 0.3),
                                       np.full_like(t, 10.0), 6.0),
        "white noise (no frequency)": (rng.normal(size=t.size), np.full_like(t, np.nan), 6.0),
    }
    out = {}
    for label, (u, w_true, w_fix) in cases.items():
        h = FrequencyEstimator(cfg, w_fix, DT).run(u)
        err = h["w_hat"] - w_true
        tail = t > 40.0
        row: dict[str, Any] = {"t": t, "err": err, "err_basis": h["w_basis"] - w_true,
                               "w_hat": h["w_hat"], "w_basis": h["w_basis"],
                               "locked_fraction": float(np.mean(h["locked"]))}
        if np.isfinite(w_true).all():
            after = 20.0 if label.startswith("step") else 0.0
            row["settle_s_to_0.05"] = _settle(t, err, 0.05, after)
            row["tail_mean_err"] = float(np.mean(err[tail]))
            row["tail_max_abs_err"] = float(np.max(np.abs(err[tail])))
            row["basis_tail_max_abs_err"] = float(np.max(np.abs(row["err_basis"][tail])))
        else:
            row["w_hat_std"] = float(np.std(h["w_hat"][t > 10.0]))
            row["w_basis_final"] = float(h["w_basis"][-1])
        out[label] = row
    return out


def closed_loop(duration_s: float) -> dict[str, Any]:
    runs: dict[str, Any] = {}
    for key in ("hoop_robot", "hoop_robot_unknown", "hoop_robot_noprior"):
        sc = load_scenario(scenario_path(key))
        r = simulate_scenario(sc, adaptive=True, duration_s=duration_s)
        m = r.metrics()
        m.update(frequency_metrics(r))
        runs[key] = {"r": r, "metrics": m}
    r = simulate_scenario(load_scenario(scenario_path("hoop_robot")), adaptive=False,
                          duration_s=duration_s)
    runs["non-adaptive"] = {"r": r, "metrics": r.metrics()}
    return runs


SWEEP: tuple[tuple[str, dict[str, Any], float | None], ...] = (
    ("as shipped", {}, None), ("start 14 rad/s (40 % above)", {}, 14.0),
    ("gain 0.2", {"gain": 0.2}, None), ("gain 1.0", {"gain": 1.0}, None),
    ("k 0.5", {"k": 0.5}, None), ("k 1.41", {"k": 1.41}, None),
    ("rate_max 0.3", {"rate_max": 0.3}, None), ("rate_max 3", {"rate_max": 3.0}, None),
    ("signal e_w", {"signal": "e_w", "amp_min": 1e-4}, None),
    ("signal e", {"signal": "e", "amp_min": 1e-5}, None))


def sweep(duration_s: float) -> dict[str, dict[str, Any]]:
    """hoop_robot_unknown adaptive with one estimator setting changed at a time."""
    base = load_scenario(scenario_path("hoop_robot_unknown"))
    out = {}
    for label, change, w_start in SWEEP:
        law = dataclasses.replace(base.law, frequency=dataclasses.replace(base.law.frequency,
                                                                          **change))
        if w_start is not None:
            law = dataclasses.replace(law, basis=dataclasses.replace(
                law.basis, window_s=2.0 * math.pi / w_start))
        r = simulate_scenario(dataclasses.replace(base, law=law), adaptive=True,
                              duration_s=duration_s)
        m = r.metrics()
        m.update(frequency_metrics(r))
        out[label] = m
    return out


def figure(cases: dict[str, Any], runs: dict[str, Any], path: Path) -> None:
    fig, axes = plt.subplots(3, 2, figsize=(11, 10.5))
    for ax, (label, c) in zip(axes[:2].flat, cases.items(), strict=True):
        if np.isfinite(c["err"]).all():
            ax.plot(c["t"], c["err"], lw=0.8, label="estimate - true")
            ax.plot(c["t"], c["err_basis"], lw=0.8, label="basis frequency - true")
            ax.set_ylim(-1.0, 1.0)
            ax.set_ylabel("frequency error [rad/s]")
        else:
            ax.plot(c["t"], c["w_hat"], lw=0.8, label="estimate")
            ax.plot(c["t"], c["w_basis"], lw=0.8, label="basis frequency (fallback)")
            ax.set_ylabel("frequency [rad/s]")
        ax.set_title(label, fontsize=10)
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    ax = axes[2, 0]
    for key in ("hoop_robot_unknown", "hoop_robot_noprior"):
        r = runs[key]["r"]
        ax.plot(r.t, r.diag[:, r.diag_names.index("w_hat")], lw=0.8, label=f"{key}: estimate")
        ax.plot(r.t, r.diag[:, r.diag_names.index("w_basis")], lw=1.2, ls="--",
                label=f"{key}: basis")
    ax.axhline(10.0, color="k", lw=0.6)
    ax.set_xlim(0.0, 60.0)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("frequency [rad/s]")
    ax.set_title("hoop robot, closed loop: disturbance at 10 rad/s", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax = axes[2, 1]
    for key, run in runs.items():
        r = run["r"]
        n = int(round(ENVELOPE_S / (r.t[1] - r.t[0])))
        m = r.pos_err.size // n
        env = r.pos_err[:m * n].reshape(m, n).max(axis=1)
        ax.semilogy(r.t[:m * n:n] + ENVELOPE_S, env, lw=1.0,
                    label=f"{key} (tail max {run['metrics']['max_abs_e_tail']:.3g} m)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"max |e| over {ENVELOPE_S:g} s [m]")
    ax.set_title("tracking error (envelope)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=HERE)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--sweep", action="store_true")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    cases = estimator_cases()
    runs = closed_loop(60.0 if args.quick else 600.0)
    figure(cases, runs, args.out / "frequency_estimator.png")
    numbers = {"estimator": {k: {kk: vv for kk, vv in c.items() if not hasattr(vv, "shape")}
                             for k, c in cases.items()},
               "closed_loop": {k: run["metrics"] for k, run in runs.items()},
               "closed_loop_s": runs["hoop_robot"]["r"].duration_s}
    ratio = {k: numbers["closed_loop"]["non-adaptive"]["max_abs_e_tail"] / v["max_abs_e_tail"]
             for k, v in numbers["closed_loop"].items() if k != "non-adaptive"}
    numbers["tail_ratio_nonadaptive_over"] = ratio
    known = numbers["closed_loop"]["hoop_robot"]["max_abs_e_tail"]
    numbers["tail_over_known"] = {k: numbers["closed_loop"][k]["max_abs_e_tail"] / known
                                  for k in ("hoop_robot_unknown", "hoop_robot_noprior")}
    if args.sweep:
        numbers["sweep"] = sweep(60.0 if args.quick else 600.0)
    text = json.dumps(numbers, indent=2, default=lambda x: None if x is None or (
        isinstance(x, float) and math.isnan(x)) else str(x))
    (args.out / "frequency_metrics.json").write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
