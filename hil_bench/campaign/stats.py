"""The statistics of a campaign's rows: pass rates with Clopper-Pearson intervals, rank
correlations, the paired comparison of two law variants. Pure functions of row lists."""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np
from scipy import stats

__all__ = ["pass_rate", "strata", "sensitivity", "paired", "worst"]


def pass_rate(rows: Iterable[dict[str, Any]], level: float = 0.95) -> dict[str, Any]:
    """k passed of n, p = k/n and its exact (Clopper-Pearson) interval
    ``binomtest(k, n).proportion_ci(level, method="exact")``."""
    flags = [bool(r["passed"]) for r in rows]
    n, k = len(flags), sum(flags)
    if n == 0:
        return {"n": 0, "passed": 0, "rate": math.nan, "ci95": [math.nan, math.nan]}
    ci = stats.binomtest(k, n).proportion_ci(level, method="exact")
    return {"n": n, "passed": k, "rate": k / n, "ci95": [float(ci.low), float(ci.high)]}


def strata(rows: list[dict[str, Any]], column: str) -> dict[str, dict[str, Any]]:
    """Pass rate per value of ``column`` (a categorical input or ``fault_applied``)."""
    values = sorted({str(r[column]) for r in rows})
    return {v: pass_rate(r for r in rows if str(r[column]) == v) for v in values}


def sensitivity(rows: list[dict[str, Any]], columns: list[str],
                metric: str = "rms_e_tail") -> dict[str, dict[str, float]]:
    """Spearman rank correlation of each numeric input with ``metric`` (finite rows) and
    with the pass flag; NaN where an input or the outcome does not vary."""
    out: dict[str, dict[str, float]] = {}
    for c in columns:
        x = np.array([r[c] for r in rows], dtype=float)
        y = np.array([r[metric] for r in rows], dtype=float)
        ok = np.isfinite(x) & np.isfinite(y)
        p = np.array([float(r["passed"]) for r in rows])
        rho_m = _spearman(x[ok], y[ok])
        rho_p = _spearman(x, p)
        out[c] = {"rho_metric": rho_m, "rho_pass": rho_p}
    return out


def _spearman(x: np.ndarray, y: np.ndarray) -> float:
    if x.size < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return math.nan
    return float(stats.spearmanr(x, y).statistic)


def paired(rows: list[dict[str, Any]], a: str, b: str,
           metric: str = "rms_e_tail") -> dict[str, Any]:
    """Law ``a`` against law ``b`` on the same draws: the 2x2 table of pass flags, the exact
    McNemar test (``binomtest`` on the discordant pairs), the median ratio b/a of
    ``metric`` and the share of draws where ``a`` has the smaller one."""
    by = {(r["draw"], r["law"]): r for r in rows}
    draws = sorted({d for d, law in by if law == a and (d, b) in by})
    ra, rb = [by[(d, a)] for d in draws], [by[(d, b)] for d in draws]
    both = sum(x["passed"] and y["passed"] for x, y in zip(ra, rb, strict=True))
    only_a = sum(x["passed"] and not y["passed"] for x, y in zip(ra, rb, strict=True))
    only_b = sum(y["passed"] and not x["passed"] for x, y in zip(ra, rb, strict=True))
    neither = len(draws) - both - only_a - only_b
    disc = only_a + only_b
    p = float(stats.binomtest(only_a, disc).pvalue) if disc else 1.0
    ma = np.array([x[metric] for x in ra], dtype=float)
    mb = np.array([y[metric] for y in rb], dtype=float)
    ok = np.isfinite(ma) & np.isfinite(mb) & (ma > 0)
    return {"a": a, "b": b, "pairs": len(draws), "both_pass": both, "only_a": only_a,
            "only_b": only_b, "neither": neither, "mcnemar_p": p,
            "median_ratio_b_over_a": float(np.median(mb[ok] / ma[ok])) if ok.any() else math.nan,
            "a_better_share": float(np.mean(ma[ok] < mb[ok])) if ok.any() else math.nan}


def _severity(r: dict[str, Any]) -> tuple:
    m = r["rms_e_tail"]
    return (bool(r["error"]), not r["completed"] and not r["safe_stop"], not r["passed"],
            m if math.isfinite(m) else math.inf)


def worst(rows: list[dict[str, Any]], k: int = 10) -> list[dict[str, Any]]:
    """The ``k`` worst runs: raised, then stopped, then failed, then by ``rms_e_tail``."""
    return sorted(rows, key=_severity, reverse=True)[:k]
