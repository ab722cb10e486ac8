"""The CubeMars demo as shipped: it completes, and its tracking error is within 1.2x of
the native profile's on the same scenario and seed (both in its report)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hil_bench.hil.demo import run_demo
from hil_bench.scenario import load_scenario

SCENARIO = (Path(__file__).resolve().parents[2] / "hil_bench" / "scenarios"
            / "hil_demo_cubemars.toml")


@pytest.mark.slow
def test_cubemars_demo_tracks_like_the_native_profile(tmp_path):
    m = run_demo(tmp_path, load_scenario(SCENARIO))
    assert m["completed"], m["fault_reason"]
    assert m["native_profile"]["completed"]
    ratio = m["rms_e_tail_ratio_vs_native"]
    print(f"rms_e_tail cubemars {m['rms_e_tail'] * 1e3:.2f} mm, native "
          f"{m['native_profile']['rms_e_tail'] * 1e3:.2f} mm, ratio {ratio:.4f}")
    assert ratio <= 1.2
    assert json.loads((tmp_path / "metrics.json").read_text())["drives"] == "cubemars"
