"""Every fault kind of the emulator's injection list shows on the console, with the
controller's reason, at the first screen update after the status frame arrived.

The console reads the in-process virtual bus through its Notifier thread while the
controller and the emulator run lock-step on the same channel (a separate thread).
"""

from __future__ import annotations

import asyncio
import uuid

import can
import pytest

from firmware_py.monitor.app import MonitorApp
from firmware_py.monitor.listener import ModelListener
from firmware_py.monitor.model import BusModel
from firmware_py.runtime.bus import make_bus
from firmware_py.runtime.output import reason_code
from hil_bench.emulator.config import FAULT_KINDS
from tests.monitor.helpers import FAULT_TARGETS, fault_run, screen_text

REFRESH_S = 0.1
# the monitor's own view of each kind: E2E rejections of the target stream, or silence
E2E_KINDS = {"corrupt_crc": ("imu_gyro", "crc"), "freeze_counter": ("encoder_0",
             "counter_repeat"), "nan_value": ("imu_gyro", "out_of_range"),
             "out_of_range": ("encoder_0", "out_of_range")}


def test_the_list_is_the_emulators() -> None:
    assert set(FAULT_TARGETS) == set(FAULT_KINDS)


async def _watch(kind: str) -> tuple:
    chan = f"mon-{uuid.uuid4().hex[:8]}"
    bus = make_bus("virtual", chan)
    listener = ModelListener(BusModel())
    notifier = can.Notifier(bus, [listener], timeout=0.05)
    app = MonitorApp(listener, None, refresh_s=REFRESH_S)
    try:
        async with app.run_test(size=(160, 60)) as pilot:
            res = await asyncio.to_thread(fault_run, kind, None, chan)
            await pilot.pause(3 * REFRESH_S)
            with listener.lock:
                arrived = listener.model.state_wall
                stream_rows = {r.name: r for r in listener.model.snapshot(
                    listener.clock()).streams}
            text = screen_text(app)
            log = list(app.refresh_log)
    finally:
        notifier.stop()
        bus.shutdown()
    return res, arrived, log, text, stream_rows


@pytest.mark.slow
@pytest.mark.parametrize("kind", FAULT_KINDS)
def test_fault_kind_shows_within_one_refresh(kind: str) -> None:
    res, arrived, log, text, rows = asyncio.run(_watch(kind))
    assert res.final_state == "fault", res.fault_reason
    expected = reason_code(res.fault_reason).name
    after = [entry for entry in log if entry[0] >= arrived]
    assert after, "no screen update after the fault arrived"
    start, state, fault = after[0]
    # the first update after the status frame arrived draws the fault with its reason
    assert state == "FAULT" and fault.split(" ")[0] == expected, (state, fault)
    # wall delay: the lock-step simulation in this process holds the GIL most of the time,
    # so updates come later than every REFRESH_S here; a stuck screen would fail this
    assert start - arrived <= 1.0, f"{start - arrived:.3f} s"
    assert "FAULT" in text and fault in text
    if kind in E2E_KINDS:
        name, reason = E2E_KINDS[kind]
        assert rows[name].rejected > 0 and rows[name].last_reject == reason
    print(f"\n{kind}: {fault!r} on screen {(start - arrived) * 1e3:.0f} ms after arrival")
