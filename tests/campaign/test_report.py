"""The report: pass rates with exact intervals, strata, pairing, worst runs, figures; CLI."""

from __future__ import annotations

import json

import pytest
from scipy import stats as sps

from hil_bench.campaign import stats
from hil_bench.campaign.report import write_report
from hil_bench.cli.main import main


def _row(i, law, passed, rms, draw=None, **kw):
    return {"index": i, "draw": i // 2 if draw is None else draw, "law": law,
            "passed": passed, "rms_e_tail": rms, "completed": True, "safe_stop": False,
            "error": "", **kw}


def test_clopper_pearson():
    rows = [_row(i, "a", i < 950, 0.01) for i in range(1000)]
    s = stats.pass_rate(rows)
    assert s["passed"] == 950 and s["rate"] == 0.95
    assert s["ci95"][0] == pytest.approx(0.935, abs=1e-3)   # CAMPAIGNS.md: [0.935, 0.963]
    assert s["ci95"][1] == pytest.approx(0.963, abs=1e-3)
    zero = stats.pass_rate([_row(i, "a", True, 0.01) for i in range(59)])
    assert 1 - zero["ci95"][0] < 0.0625                     # rule of three: ~3/59


def test_paired_and_worst():
    rows = []
    for d in range(10):
        rows.append(_row(2 * d, "adaptive", True, 0.01 * (d + 1), draw=d))
        rows.append(_row(2 * d + 1, "nonadaptive", d < 3, 0.04 * (d + 1), draw=d))
    p = stats.paired(rows, "adaptive", "nonadaptive")
    assert (p["both_pass"], p["only_a"], p["only_b"], p["neither"]) == (3, 7, 0, 0)
    assert p["mcnemar_p"] == pytest.approx(sps.binomtest(7, 7).pvalue)
    assert p["median_ratio_b_over_a"] == pytest.approx(4.0)
    assert p["a_better_share"] == 1.0
    w = stats.worst(rows, 3)
    assert [r["index"] for r in w] == [19, 17, 15]


def test_spearman_sign():
    rows = [_row(i, "a", i < 5, 0.01 * i, **{"in:x": float(i), "in:y": float(-i)})
            for i in range(10)]
    s = stats.sensitivity(rows, ["in:x", "in:y"])
    assert s["in:x"]["rho_metric"] == pytest.approx(1.0)
    assert s["in:y"]["rho_metric"] == pytest.approx(-1.0)
    assert s["in:x"]["rho_pass"] < 0


def test_report_of_the_tiny_campaign(tiny, serial_rows, tmp_path):
    from hil_bench.campaign.store import Store

    out = tmp_path / "r"
    store = Store(out)
    store.open(tiny, resume=False)
    store.write_batch(serial_rows)
    s = write_report(tiny, out)
    assert s["runs"] == tiny.n_runs
    assert set(s["laws"]) == {"adaptive", "nonadaptive"}
    assert s["laws"]["adaptive"]["n"] == tiny.campaign.draws
    assert s["paired"]["pairs"] == tiny.campaign.draws
    assert len(s["worst"]["adaptive"]) == tiny.campaign.draws
    assert all(w["law"] == "nonadaptive" for w in s["worst"]["nonadaptive"])
    assert "--rerun" in s["worst"]["adaptive"][0]["command"]
    for f in ("report.md", "summary.json", "error_distribution.png", "paired.png",
              "inputs_vs_metric.png", "sensitivity.png"):
        assert (out / f).stat().st_size > 0, f
    assert json.loads((out / "summary.json").read_text())["runs"] == tiny.n_runs
    assert "Clopper-Pearson" in (out / "report.md").read_text()


def test_report_pairs_the_adaptive_law_with_each_baseline(tmp_path):
    from hil_bench.campaign.engine import run_campaign
    from hil_bench.campaign.spec import load_spec

    from .conftest import TINY

    p = tmp_path / "four.toml"
    p.write_text(TINY.replace('laws = ["adaptive", "nonadaptive"]',
                              'laws = ["adaptive", "nonadaptive", "integral", '
                              '"adaptive_integral"]'))
    spec = load_spec(p)
    out = tmp_path / "o"
    run_campaign(spec, out, workers=0, progress=False, limit=3)
    s = write_report(spec, out)
    assert list(s["laws"]) == ["adaptive", "nonadaptive", "integral", "adaptive_integral"]
    for law in s["laws"]:
        r = s["laws"][law]
        assert r["n"] == 3 and 0.0 <= r["ci95"][0] <= r["rate"] <= r["ci95"][1] <= 1.0
        assert set(s["metric_quantiles"][law]) >= {"p50", "p95"}
        assert s["feasibility"]["laws"][law]["n"] <= 3
    assert set(s["comparisons"]) == {"nonadaptive", "integral", "adaptive_integral"}
    assert set(s["comparisons_adaptive_integral"]) == {"adaptive", "nonadaptive", "integral"}
    for a, key in (("adaptive", "comparisons"),
                   ("adaptive_integral", "comparisons_adaptive_integral")):
        for b, c in s[key].items():
            assert (c["a"], c["b"], c["pairs"]) == (a, b, 3)
            assert c["both_pass"] + c["only_a"] + c["only_b"] + c["neither"] == 3
    assert s["paired"] == s["comparisons"]["nonadaptive"]
    md = (out / "report.md").read_text()
    assert "## Adaptive against non-adaptive on the same draws" in md
    assert "## Adaptive against non-adaptive with integral action on the same draws" in md
    assert "| integral |" in md and "| adaptive_integral |" in md
    assert ("## Adaptive with integral action against non-adaptive with integral action on "
            "the same draws") in md
    assert (out / "paired.png").stat().st_size > 0


def test_cli_runs_reports_and_reruns(tiny_path, tmp_path, capsys):
    out = tmp_path / "c"
    assert main(["campaign", "--spec", str(tiny_path), "--out", str(out), "--workers", "0",
                 "--limit", "1", "--no-progress"]) == 0
    assert "Clopper-Pearson" in capsys.readouterr().out
    assert (out / "report.md").exists()
    stored = {r["index"]: r for r in
              __import__("hil_bench.campaign.store").campaign.store.Store(out).rows()}
    assert sorted(stored) == [0, 1]
    assert main(["campaign", "--spec", str(tiny_path), "--out", str(out / "rerun-1"),
                 "--rerun", "1"]) == 0
    row = json.loads((out / "rerun-1" / "row.json").read_text())
    assert row["rms_e_tail"] == stored[1]["rms_e_tail"]
    assert (out / "rerun-1" / "position_error.png").exists()


def test_cli_bad_spec_is_a_clear_error(tmp_path, capsys):
    p = tmp_path / "bad.toml"
    p.write_text("[campaign]\nname = 'x'\n")
    assert main(["campaign", "--spec", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "bad.toml" in err and "campaign" in err
