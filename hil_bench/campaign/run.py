"""One run of a campaign: a pure function of (spec, run index) -> one row of metrics.

Run ``index`` is draw ``index // len(laws)`` with law variant ``laws[index % len(laws)]``;
its inputs come from the design, its sensor-noise and fault seed from
``SeedSequence(seed, spawn_key=(draw,))``, so it reproduces alone, bit for bit, on any
worker with the same code. ``offline``: the sampled closed loop with the true state
(``hil_bench.sim``); ``hil``: controller and emulator lock-step over the virtual bus
(``hil_bench.hil.run``) with sensor noise, the EKF, the runtime and injected faults. A run
that raises is a row with ``error`` set and ``passed = False``, never a missing row.
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
import time
import traceback
from typing import Any

import numpy as np

from hil_bench.campaign.apply import faults_for, scenario_for
from hil_bench.campaign.design import draw, run_seed
from hil_bench.campaign.spec import (
    ADAPTIVE_LAWS,
    INTEGRAL_LAWS,
    LEARNT_LAWS,
    NO_FAULT,
    CampaignSpec,
    Criteria,
)

__all__ = ["run_index", "simulate_index", "judge", "METRICS", "input_column"]

#: metric columns of a row (besides index, draw, law, mode, seed, inputs, passed, error)
METRICS = ("completed", "reason", "duration_s", "rms_e_tail", "max_abs_e_tail",
           "max_abs_tau", "max_abs_q", "safe_stop")


def input_column(key: str) -> str:
    """Column name of an input in the results store."""
    return f"in:{key}"


def _with_law(scenario: Any, law: str) -> Any:
    """The scenario with law variant ``law`` (spec.LAWS): ``adaptive``, ``nonadaptive`` (the
    same law without adaptation), ``integral`` (without adaptation, with integral action),
    ``adaptive_integral`` (with both), ``adaptive_integral_learnt`` (with both and the learnt
    frequency: the base's ``[law.frequency]`` if it enables it, else the ball law's
    ``LEARNT_FREQUENCY``; the other variants with the base's)."""
    freq = scenario.law.frequency
    if law in LEARNT_LAWS:
        if not freq.enabled:
            from firmware_py.control.ball_robot import LEARNT_FREQUENCY

            freq = LEARNT_FREQUENCY
    return dataclasses.replace(scenario, law=dataclasses.replace(
        scenario.law, adaptive=law in ADAPTIVE_LAWS, integral=law in INTEGRAL_LAWS,
        frequency=freq))


def simulate_index(spec: CampaignSpec, index: int) -> tuple[Any, Any, dict[str, Any]]:
    """(scenario, raw result, metrics) of run ``index``: the full run, for figures."""
    d, law = spec.split(index)
    values = draw(spec, d)
    mode = spec.campaign.mode
    scenario = _with_law(scenario_for(spec, values, mode), law)
    if mode == "offline":
        from hil_bench.sim import simulate_scenario

        res = simulate_scenario(scenario)
        m = res.metrics()
        q = res.plant[:, 9:11] if res.plant.size else np.zeros((0, 2))
        m["max_abs_q"] = float(np.max(np.abs(q))) if q.size else math.nan
        m["safe_stop"] = False
        return scenario, res, m
    from hil_bench.hil.auth import throwaway_auth
    from hil_bench.hil.demo import metrics as hil_metrics
    from hil_bench.hil.run import run_hil

    with tempfile.TemporaryDirectory(prefix="campaign-auth-") as folder:
        # each run its own key and freshness files: runs in parallel share nothing
        auth = throwaway_auth(folder) if spec.campaign.auth else None
        res = run_hil(scenario, seed=run_seed(spec, d),
                      faults=faults_for(spec, values, run_seed(spec, d)), auth=auth)
    hm = hil_metrics(res, None, scenario)
    n = res.t.size
    m = {k: hm[k] for k in ("duration_s", "rms_e_tail", "max_abs_e_tail", "max_abs_tau",
                            "completed")}
    m["reason"] = "completed" if hm["completed"] else str(hm["fault_reason"])
    m["max_abs_q"] = float(np.max(np.abs(res.y[:, 9:11]))) if n else math.nan
    # a safe stop: the controller faulted, said why, and the drives ended at zero torque
    m["safe_stop"] = bool(res.final_state == "fault" and res.fault_reason
                          and n and float(np.max(np.abs(res.tau_applied[-1]))) == 0.0)
    return scenario, res, m


def judge(c: Criteria, m: dict[str, Any], faulted: bool) -> bool:
    """Whether metrics ``m`` pass ``c``; a run with an injected fault also passes by a safe
    stop (it either rides the fault out within the criteria or stops at zero torque)."""
    if faulted and m.get("safe_stop"):
        return True

    def within(v: Any, limit: float | None) -> bool:
        return limit is None or (v is not None and math.isfinite(v) and v <= limit)

    if c.require_completed and not m.get("completed"):
        return False
    return (within(m.get("rms_e_tail"), c.rms_e_tail_max)
            and within(m.get("max_abs_e_tail"), c.max_abs_e_tail_max)
            and within(m.get("max_abs_q"), c.max_abs_q_max))


def run_index(spec: CampaignSpec, index: int) -> dict[str, Any]:
    """The stored row of run ``index`` (module docstring)."""
    d, law = spec.split(index)
    values = draw(spec, d)
    mode = spec.campaign.mode
    row: dict[str, Any] = {"index": index, "draw": d, "law": law, "mode": mode,
                           "seed": run_seed(spec, d)}
    for k, v in values.items():
        row[input_column(k)] = v
    faulted = mode == "hil" and faults_for(spec, values, 0) is not None
    row["fault_applied"] = values.get("fault", NO_FAULT) if faulted else NO_FAULT
    wall0 = time.perf_counter()
    try:
        _, _, m = simulate_index(spec, index)
        row.update({k: m[k] for k in METRICS})
        row["reason"] = str(row["reason"])
        row["error"] = ""
        row["passed"] = judge(spec.criteria, m, faulted)
    except Exception as exc:  # recorded as a failed run, never lost
        row.update({"completed": False, "reason": "error", "duration_s": math.nan,
                    "rms_e_tail": math.nan, "max_abs_e_tail": math.nan,
                    "max_abs_tau": math.nan, "max_abs_q": math.nan, "safe_stop": False,
                    "passed": False,
                    "error": "".join(traceback.format_exception_only(exc)).strip()[-2000:]})
    row["wall_s"] = time.perf_counter() - wall0
    for k in ("duration_s", "rms_e_tail", "max_abs_e_tail", "max_abs_tau", "max_abs_q"):
        row[k] = math.nan if row[k] is None else float(row[k])
    return row
