"""A short lock-step demo run (controller + emulator on the virtual bus, with the
localizer's position fixes) with its ``run.mcap``, shared by the module's tests."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

DURATION_S = 0.8      # 400 control periods after the release: boot, arm, running
SCENARIO = "hil_localizer"


@pytest.fixture(scope="session")
def demo_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    """(report folder, metrics) of a noise-free demo run without the offline simulation."""
    from hil_bench.hil.demo import run_demo
    from hil_bench.scenario import load_scenario, scenario_path

    out = tmp_path_factory.mktemp("demo")
    m = run_demo(out, load_scenario(scenario_path(SCENARIO)), noise=False,
                 duration_s=DURATION_S, with_sim=False)
    assert m["completed"] and m["mcap"] == "run.mcap"
    return out, m


@pytest.fixture(scope="session")
def demo_channels(demo_run: tuple[Path, dict[str, Any]]) -> dict[str, Any]:
    from tests.foxglove_io.helpers import read_mcap

    return read_mcap(demo_run[0] / "run.mcap")
