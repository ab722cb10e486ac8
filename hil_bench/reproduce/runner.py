"""Run every reproduction scenario adaptive and non-adaptive and collect metrics.

Pure orchestration over :func:`hil_bench.sim.simulate_scenario`; files are written by
:mod:`hil_bench.reproduce.report`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from firmware_py.config.typed import ConfigError
from firmware_py.control import registry
from hil_bench.scenario import Scenario, load_scenario, scenario_path
from hil_bench.sim import SimResult, simulate_scenario

__all__ = ["SCENARIO_KEYS", "CONTROLLERS", "ScenarioRun", "plan", "run_scenario", "quick_variant",
           "frequency_metrics", "UNKNOWN_FREQUENCY_KEYS"]

SCENARIO_KEYS: tuple[str, ...] = ("hoop", "hoop_sampled", "hoop_robot", "hoop_robot_unknown",
                                  "hoop_robot_noprior", "ball_paper", "ball_sampled",
                                  "ball_robot")
CONTROLLERS: tuple[str, ...] = ("adaptive", "nonadaptive")
# the hoop robot with the disturbance's frequency learnt, compared with "hoop_robot" (told it)
UNKNOWN_FREQUENCY_KEYS: tuple[str, ...] = ("hoop_robot_unknown", "hoop_robot_noprior")
QUICK_DURATION_S = 1.0
QUICK_CONTINUOUS_HZ = 2000.0


@dataclass
class ScenarioRun:
    """One scenario's outcome: the loaded scenario (or why it is missing) and its runs."""

    key: str
    scenario: Scenario | None = None
    missing: str | None = None
    results: dict[str, SimResult] = field(default_factory=dict)

    def metrics(self) -> dict[str, dict[str, Any]]:
        if self.missing is not None:
            return {c: {"duration_s": 0.0, "max_abs_e_tail": None, "rms_e_tail": None,
                        "max_abs_tau": None, "completed": False,
                        "reason": f"missing: {self.missing}"} for c in CONTROLLERS}
        out = {}
        for c, r in self.results.items():
            m = r.metrics()
            m.update(mode=r.mode, rate_hz=r.rate_hz, planned_s=r.planned_s,
                     wall_s=round(r.wall_s, 3))
            m.update(frequency_metrics(r))
            out[c] = m
        return out


def frequency_metrics(r: SimResult) -> dict[str, Any]:
    """What the frequency estimator of a learnt basis did (empty for a law without one, or the
    non-adaptive baseline, whose estimator does not run): final estimate, basis frequency and
    lock [rad/s], the time from which it stayed locked [s] (None: not locked at the end), and
    mean / standard deviation of the estimate over the tail."""
    if "w_hat" not in r.diag_names or not r.adaptive or r.t.size == 0:
        return {}
    iw, ib, il = (r.diag_names.index(n) for n in ("w_hat", "w_basis", "locked"))
    w, locked, tail = r.diag[:, iw], r.diag[:, il] > 0.5, r.tail()
    lock_s = None
    if locked[-1]:
        unlocked = np.nonzero(~locked)[0]
        lock_s = float(r.t[unlocked[-1] + 1]) if unlocked.size else float(r.t[0])
    return {"w_hat_final": float(w[-1]), "w_basis_final": float(r.diag[-1, ib]),
            "locked_final": bool(locked[-1]), "lock_s": lock_s,
            "w_hat_tail_mean": float(np.mean(w[tail])), "w_hat_tail_std": float(np.std(w[tail]))}


def quick_variant(scenario: Scenario) -> Scenario:
    """The scenario shortened for smoke tests (``--quick``)."""
    info = dataclasses.replace(scenario.scenario,
                               duration_s=min(scenario.scenario.duration_s, QUICK_DURATION_S))
    sim = dataclasses.replace(scenario.sim,
                              continuous_hz=min(scenario.sim.continuous_hz, QUICK_CONTINUOUS_HZ))
    return dataclasses.replace(scenario, scenario=info, sim=sim)


def plan(keys: Sequence[str], quick: bool = False) -> list[ScenarioRun]:
    """Load the scenarios of ``keys``; a missing file or law module is recorded, not raised."""
    runs = []
    for key in keys:
        path = scenario_path(key)
        run = ScenarioRun(key)
        if not path.exists():
            run.missing = f"scenario file {path.name} not found"
        else:
            try:
                sc = load_scenario(path)
                if not registry.available(sc.law.kind):
                    run.missing = f"law module for kind {sc.law.kind!r} not found"
                else:
                    run.scenario = quick_variant(sc) if quick else sc
            except ConfigError as exc:
                run.missing = f"invalid scenario: {exc}"
        runs.append(run)
    return runs


def run_scenario(run: ScenarioRun, progress: Callable[[float], None] | None = None) -> None:
    """Simulate ``run.scenario`` with the adaptive law and its non-adaptive baseline."""
    if run.scenario is None:
        return
    for c in CONTROLLERS:
        try:
            run.results[c] = simulate_scenario(run.scenario, adaptive=(c == "adaptive"),
                                               progress=progress)
        except (ImportError, NotImplementedError, ValueError) as exc:
            run.missing = f"{c} run failed: {exc}"
            run.results.clear()
            return
