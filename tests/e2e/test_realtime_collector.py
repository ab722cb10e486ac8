"""The real-time shells run under the collector policy (can_protocol.collector): the heap
frozen after start-up, no pass of the older generations while torque is applied, and
automatic collection back as it was when the loop ends; ``[runtime] collector =
"python"`` leaves CPython's collector alone."""

from __future__ import annotations

import gc
import logging

import pytest

from firmware_py.runtime.bus import make_bus
from firmware_py.runtime.process import run_controller
from hil_bench.hil.run import run_hil
from hil_bench.hil.setup import scenario_with


@pytest.fixture
def thawed():
    gc.unfreeze()
    assert gc.isenabled() and gc.get_freeze_count() == 0
    yield
    gc.unfreeze()
    gc.enable()


def test_in_process_realtime_run_freezes_and_restores(thawed) -> None:
    res = run_hil(scenario_with({}), duration_s=1.0, realtime=True)
    assert gc.isenabled(), "automatic collection not restored"
    assert gc.get_freeze_count() > 10_000, "the start-up heap was not frozen"
    assert res.loop is not None and res.loop.ticks > 100
    # torque was applied (the robot was driven) and no old-generation pass ran meanwhile
    assert "running" in res.states
    assert res.loop.gc_running_old_passes == 0


def test_python_policy_leaves_the_collector_alone(thawed) -> None:
    res = run_hil(scenario_with({"runtime": {"collector": "python"}}), duration_s=0.3,
                  realtime=True)
    assert gc.get_freeze_count() == 0
    assert res.loop.gc_passes == (0, 0, 0)       # no policy, nothing counted


def test_controller_process_freezes_after_start_up_and_restores(thawed, caplog) -> None:
    scenario = scenario_with({"runtime": {"timing": "realtime"}})
    with caplog.at_level(logging.INFO, logger="firmware_py"), \
            make_bus("virtual", f"collector-{id(caplog)}") as bus:
        core = run_controller(scenario.controller, bus, lockstep=False, duration_s=0.3)
    assert core.ticks > 50
    said = [r.getMessage() for r in caplog.records]
    assert any("collector frozen" in m for m in said), said
    done = next(m for m in said if " ticks, jitter" in m)
    assert "collector passes" in done
    assert gc.isenabled() and gc.get_freeze_count() > 0


def test_a_bad_policy_name_is_refused_at_load() -> None:
    from firmware_py.config.typed import ConfigError
    with pytest.raises(ConfigError, match="collector"):
        scenario_with({"runtime": {"collector": "generational"}})
