"""The drive panel of the moteus family, headless, on a lock-step HIL run of the moteus
demo (CAN FD frames on the in-process virtual bus): servo modes and fault codes by name,
motor-side position / velocity / torque as the replies carry them, the last command to
each servo, every moteus frame counted under its stream and none left unexplained."""

from __future__ import annotations

import asyncio
import math
import uuid

import can
import pytest

import can_protocol.moteus as mo
from firmware_py.monitor.app import MonitorApp
from firmware_py.monitor.listener import ModelListener
from firmware_py.monitor.model import BusModel
from firmware_py.runtime.bus import make_bus
from hil_bench.hil.run import run_hil
from tests.drives.helpers import moteus_replies, moteus_scenario
from tests.monitor.helpers import screen_text, wait_for_frames

REFRESH_S = 0.1
T_FAULT = 0.3


async def _watch(scenario, duration_s: float):
    chan = f"mon-{uuid.uuid4().hex[:8]}"
    bus = make_bus("virtual", chan, fd=True)
    model = BusModel(scenario.controller.bus, scenario.controller.drives)
    listener = ModelListener(model)
    notifier = can.Notifier(bus, [listener], timeout=0.05)
    app = MonitorApp(listener, None, refresh_s=REFRESH_S)
    try:
        async with app.run_test(size=(160, 60)) as pilot:
            res = await asyncio.to_thread(run_hil, scenario, duration_s=duration_s,
                                          noise=True, channel=chan, keep_frames=True)
            await asyncio.to_thread(wait_for_frames, listener, len(res.frames))
            await pilot.pause(3 * REFRESH_S)
            text = screen_text(app)
            drives = app.query_one("#drives").content.plain
    finally:
        notifier.stop()
        bus.shutdown()
    return res, model, text, drives


def _last_reply(frames: list[can.Message], node: int) -> dict:
    return [v for _, n, v in moteus_replies(frames) if n == node][-1]


@pytest.mark.slow
def test_moteus_run_on_the_console() -> None:
    scenario = moteus_scenario()
    res, model, text, drives = asyncio.run(_watch(scenario, 1.0))
    assert res.final_state == "running"
    s = model.snapshot(model.last_wall)
    assert s.drives_family == "moteus"
    assert [d.state for d in s.drives] == ["POSITION"] * 2
    assert all(not d.errors and not d.faulted for d in s.drives)
    assert all(d.command.startswith("torque ") for d in s.drives)
    # the panel's values are the last reply's (parsed here by the moteus package)
    for d, jd in zip(s.drives, scenario.controller.drives.joints, strict=True):
        reply = _last_reply(res.frames, jd.node)
        assert d.position_rev == pytest.approx(reply[mo.Register.POSITION], abs=1e-6)
        assert d.velocity_rev_s == pytest.approx(reply[mo.Register.VELOCITY], abs=1e-6)
        assert d.torque_nm == pytest.approx(reply[mo.Register.TORQUE], abs=1e-6)
    rows = {r.name: r for r in s.streams}
    for j in (0, 1):
        assert rows[f"moteus{j}_reply"].frames > 400
        assert rows[f"moteus{j}_command"].frames > 400
    assert s.other_ids == 0 and model.adapter.unparsed == 0
    assert len(s.angle[0]) > 400 and all(math.isfinite(a) for a in s.angle[0])
    # the commanded torques come from the command frames (joint side), one per period
    assert len(s.torque_cmd[0]) > 400 and any(v != 0.0 for v in s.torque_cmd[0])
    assert s.period_s == pytest.approx(0.002, rel=1e-6)
    # FD frames count at their FD duration: the bus load is that of the demo's frames
    assert 0.05 < s.busload < 0.9
    assert "drive (moteus)" in drives and drives.count("POSITION") == 2
    assert "servo 0 (id 1)" in drives and "servo 1 (id 3)" in drives
    assert "command: torque" in drives
    assert "moteus0_reply" in text and "RUNNING" in text
    print("\n" + drives)


@pytest.mark.slow
def test_moteus_fault_code_by_name_on_the_console() -> None:
    scenario = moteus_scenario({"moteus_emulator": {
        "faults": [{"kind": "motor_driver_fault", "node": 1, "start_s": T_FAULT}]}})
    res, model, text, drives = asyncio.run(_watch(scenario, T_FAULT + 0.2))
    assert res.final_state == "fault"
    s = model.snapshot(model.last_wall)
    bad, good = s.drives
    # the controller's stop clears the servo's latched fault (mode 0): the panel keeps
    # the fault seen, with its time, and the history has both changes
    assert bad.state == "STOPPED" and good.state == "STOPPED"
    assert bad.last_fault.startswith("MOTOR_DRIVER_FAULT at ") and not good.last_fault
    assert all(d.command == "query" for d in s.drives)      # stopped: queries only
    history = [e.text for e in s.history]
    i = history.index("servo 0 (id 1): POSITION -> FAULT (MOTOR_DRIVER_FAULT)")
    assert "servo 0 (id 1): FAULT -> STOPPED" in history[i + 1:]
    assert "last fault: MOTOR_DRIVER_FAULT at" in drives and "FAULT" in text
    print("\n" + drives)
