"""The drive panel of the ODrive family on a lock-step HIL run with ODrive drives: axis
states by name, every ODrive stream counted, no frame left unexplained."""

from __future__ import annotations

import uuid

import can
import pytest

from firmware_py.monitor.listener import ModelListener
from firmware_py.monitor.model import BusModel
from firmware_py.runtime.bus import make_bus
from hil_bench.hil.run import run_hil
from tests.drives.helpers import odrive_scenario
from tests.monitor.helpers import wait_for_frames


@pytest.mark.slow
def test_odrive_run_on_the_console() -> None:
    scenario = odrive_scenario()
    drives = scenario.controller.drives
    chan = f"mon-{uuid.uuid4().hex[:8]}"
    bus = make_bus("virtual", chan)
    model = BusModel(scenario.controller.bus, drives)
    listener = ModelListener(model)
    notifier = can.Notifier(bus, [listener], timeout=0.05)
    try:
        res = run_hil(scenario, duration_s=1.0, noise=True, channel=chan, keep_frames=True)
        wait_for_frames(listener, len(res.frames))
    finally:
        notifier.stop()
        bus.shutdown()
    s = model.snapshot(model.last_wall)
    assert res.final_state == "running"
    assert s.drives_family == "odrive"
    assert [d.state for d in s.drives] == ["CLOSED_LOOP_CONTROL"] * 2
    assert all(not d.errors for d in s.drives)
    names = {r.name for r in s.streams}
    for j in (0, 1):
        assert f"odrive{j}_heartbeat" in names and f"odrive{j}_get_encoder_estimates" in names
    assert s.other_ids == 0
    assert len(s.angle[0]) > 100 and s.state == "RUNNING"
    # the torque commands are ODrive Set_Input_Torque frames: on the plot, loop period 2 ms
    assert len(s.torque_cmd[0]) > 400 and len(s.torque_cmd[1]) > 400
    assert s.period_s == pytest.approx(0.002, rel=1e-6)
