"""The reproduction's claim for the hoop robot with its frequency learnt, and its metrics."""

from __future__ import annotations

import pytest

from hil_bench.reproduce.report import _frequency_md, claim_checks
from hil_bench.reproduce.runner import SCENARIO_KEYS, UNKNOWN_FREQUENCY_KEYS


def _run(a: float, n: float, done: bool = True, **extra: object) -> dict:
    row = {"max_abs_e_tail": a, "completed": done, "reason": "completed", "duration_s": 600.0,
           "rms_e_tail": a / 2, "max_abs_tau": 1.0}
    return {"adaptive": dict(row, **extra),
            "nonadaptive": dict(row, max_abs_e_tail=n, rms_e_tail=n / 2)}


def _claim(metrics: dict, key: str) -> tuple[str, bool | None, str]:
    return next(c for c in claim_checks(metrics) if c[0].startswith(key + ":"))


def test_the_unknown_frequency_scenarios_are_reproduced() -> None:
    assert set(UNKNOWN_FREQUENCY_KEYS) <= set(SCENARIO_KEYS)
    assert SCENARIO_KEYS.index("hoop_robot") < SCENARIO_KEYS.index("hoop_robot_unknown")


@pytest.mark.parametrize("a, n, known, holds", [
    (2.7e-3, 1.15e-2, 2.85e-3, True),     # 4.26x, 0.95x told
    (3.0e-3, 1.15e-2, 2.85e-3, False),    # 3.8x below non-adaptive: short of 4x
    (2.0e-3, 1.15e-2, 1.5e-3, False),     # 5.75x, but 1.33x the told law
])
def test_claim_needs_both_ratios(a: float, n: float, known: float, holds: bool) -> None:
    m = {"hoop_robot": _run(known, n), "hoop_robot_unknown": _run(a, n, w_hat_final=10.0)}
    claim, ok, numbers = _claim(m, "hoop_robot_unknown")
    assert ok is holds
    assert "4x" in claim and "1.3x" in claim and f"{n / a:.2f}x" in numbers


def test_claim_without_the_told_law_is_not_decided_unless_it_already_fails() -> None:
    assert _claim({"hoop_robot_noprior": _run(2.7e-3, 1.15e-2)}, "hoop_robot_noprior")[1] is None
    assert _claim({"hoop_robot_noprior": _run(5e-3, 1.15e-2)}, "hoop_robot_noprior")[1] is False
    m = {"hoop_robot": _run(2.85e-3, 1.15e-2), "hoop_robot_noprior": _run(2.7e-3, 1.15e-2, False)}
    assert _claim(m, "hoop_robot_noprior")[1] is False  # not completed


def test_frequency_table_lists_only_runs_with_an_estimator() -> None:
    m = {"hoop_robot": _run(2.85e-3, 1.15e-2),
         "hoop_robot_unknown": _run(2.7e-3, 1.15e-2, w_hat_final=10.0396, w_basis_final=10.0175,
                                    lock_s=15.9, w_hat_tail_mean=9.9995, w_hat_tail_std=0.056)}
    text = "\n".join(_frequency_md(m))
    assert "| hoop_robot_unknown | 10.0396 | 10.0175 | 15.9 | 9.9995 | 0.056 |" in text
    assert "| hoop_robot |" not in text
    assert _frequency_md({"hoop_robot": _run(2.85e-3, 1.15e-2)}) == []
