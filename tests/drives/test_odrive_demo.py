"""The ODrive demo as shipped: it completes, and its tracking error is within 1.2x of the
native profile's on the same scenario and seed (both in its report)."""

from __future__ import annotations

import json

import pytest

from hil_bench.hil.demo import run_demo
from hil_bench.scenario import load_scenario
from tests.drives.test_odrive_cli import SCENARIO


@pytest.mark.slow
def test_odrive_demo_tracks_like_the_native_profile(tmp_path):
    m = run_demo(tmp_path, load_scenario(SCENARIO))
    assert m["completed"], m["fault_reason"]
    assert m["native_profile"]["completed"]
    ratio = m["rms_e_tail_ratio_vs_native"]
    print(f"rms_e_tail odrive {m['rms_e_tail'] * 1e3:.2f} mm, native "
          f"{m['native_profile']['rms_e_tail'] * 1e3:.2f} mm, ratio {ratio:.4f}")
    assert ratio <= 1.2
    report = (tmp_path / "report.md").read_text()
    assert "native drive profile" in report
    assert json.loads((tmp_path / "metrics.json").read_text())["drives"] == "odrive"
