"""``hil-bench reproduce`` in-process through main(): files, metrics keys, missing scenarios."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hil_bench.cli.main import main
from hil_bench.reproduce import runner

KEYS = {"duration_s", "max_abs_e_tail", "rms_e_tail", "max_abs_tau", "completed", "reason"}


@pytest.mark.slow
def test_quick_reproduce_writes_metrics_figures_and_report(tmp_path: Path) -> None:
    out = tmp_path / "rep"
    status = main(["reproduce", "--out", str(out), "--quick", "--no-progress",
                   "--only", "hoop_sampled,hoop_robot,ball_sampled"])
    assert status == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics) == {"hoop_sampled", "hoop_robot", "ball_sampled"}
    for m in metrics.values():
        assert set(m) == {"adaptive", "nonadaptive"}
        for c in m.values():
            assert KEYS <= set(c)
            assert abs(c["duration_s"] - 1.0) < 1e-6 and c["completed"]
    for key in metrics:
        for c in ("adaptive", "nonadaptive"):
            assert (out / f"{key}_{c}.png").stat().st_size > 1000
    report = (out / "report.md").read_text()
    assert "| hoop_robot | adaptive |" in report and "![hoop_robot adaptive]" in report
    assert "Quick mode" in report


def test_missing_scenario_is_reported_honestly(tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    real = runner.scenario_path
    monkeypatch.setattr(runner, "scenario_path",
                        lambda k: tmp_path / "absent.toml" if k == "ball_robot" else real(k))
    out = tmp_path / "rep"
    assert main(["reproduce", "--out", str(out), "--quick", "--no-progress",
                 "--only", "ball_robot"]) == 0
    m = json.loads((out / "metrics.json").read_text())["ball_robot"]
    assert not m["adaptive"]["completed"] and m["adaptive"]["reason"].startswith("missing")
    assert "not decided" in (out / "report.md").read_text()


def test_unknown_key_is_an_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["reproduce", "--out", str(tmp_path), "--only", "hoop,nope", "--quick",
                 "--no-progress"]) == 2
    assert "unknown scenario keys ['nope']" in capsys.readouterr().err


def test_study_tables_and_ablation_figure(tmp_path: Path) -> None:
    from hil_bench.reproduce.report import _studies_md

    row = {"max_abs_e_tail": 1e-3, "rms_e_tail": 5e-4, "max_abs_tau": 2.0, "completed": True,
           "reason": "completed",
           "duration_s": 10.0, "max_theta_tail_deg": 20.0}
    bad = dict(row, completed=False, duration_s=3.2, reason="diverged")
    studies = {"rates": {"law": {"100": {"adaptive": bad, "nonadaptive": row},
                                 "500": {"adaptive": row, "nonadaptive": row}}},
               "ablation": {"a": {"adaptive": bad, "nonadaptive": row},
                            "b": {"adaptive": row, "nonadaptive": row}},
               "ablation_s": 10.0,
               "ball_inertia": {"Js 1x thin, Jpc 0.02": {"adaptive": bad, "nonadaptive": row}},
               "ball_step": {"10000 Hz": {"adaptive": bad, "nonadaptive": row}},
               "ball_realistic": {"paper": {"adaptive": bad, "nonadaptive": row}}}
    text = "\n".join(_studies_md(studies, tmp_path))
    assert "| law | adaptive | div 3.2 s | 0.001 |" in text
    assert (tmp_path / "hoop_robot_ablation.png").stat().st_size > 1000
    assert "| Js 1x thin, Jpc 0.02 | adaptive | False | 3.2 |" in text
    assert "1 of 2 runs complete" in text
    assert "| 10000 Hz | nonadaptive | True | 10 | completed |" in text
    assert "| paper | adaptive | False | 3.2 | 0.0005 | 2 | diverged |" in text
