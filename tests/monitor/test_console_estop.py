"""The E-stop key puts the E-stop frame on the bus within 50 ms of the key press while the
console plots a 500 Hz bus, and the console shows the controller's ESTOP as the
command's confirmation.

The controller and the emulator run lock-step on the in-process virtual bus (a thread,
500 Hz of virtual time, faster than real time) on the console's channel, so the
console's E-stop frame reaches the real controller. Keys come both ways a driver
delivers them: from the test pilot on the event loop, and from another thread calling
the driver's ``send_message`` as a terminal's input thread does.
"""

from __future__ import annotations

import asyncio
import threading
import time
import uuid

import can
import pytest
from textual import events

import can_protocol as cp
from firmware_py.monitor.app import MonitorApp
from firmware_py.monitor.commands import CommandPort
from firmware_py.monitor.listener import ModelListener
from firmware_py.monitor.model import BusModel
from firmware_py.runtime.bus import make_bus
from hil_bench.hil.run import run_hil
from hil_bench.hil.setup import default_scenario
from tests.monitor.helpers import screen_text

CFG = cp.BusConfig()
ESTOP_ID = cp.frame_id(CFG, cp.Function.ESTOP, CFG.bench)
PRESSES = 6          # per path


class _InputThread:
    """A waiting thread that hands a key to the driver, as a terminal's input thread."""

    def __init__(self, driver) -> None:
        self.driver = driver
        self.go = threading.Event()
        self.stop = False
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while True:
            self.go.wait()
            self.go.clear()
            if self.stop:
                return
            self.driver.send_message(events.Key("space", " "))


def _paced(wall0: list[float]):
    """An operator hook that holds lock-step at real time (a 500 Hz bus in wall time)."""
    def hook(plant_time: float) -> list:
        if not wall0:
            wall0.append(time.monotonic() - plant_time)
        # behind or not, give the other threads the interpreter once a step
        time.sleep(max(wall0[0] + plant_time - time.monotonic(), 1e-4))
        return []
    return hook


class _Observer(can.Listener):
    """Another node on the bus: when each E-stop frame arrived (monotonic clock)."""

    def __init__(self) -> None:
        self.seen: list[float] = []
        self.event = threading.Event()

    def on_message_received(self, msg: can.Message) -> None:
        if msg.arbitration_id == ESTOP_ID:
            self.seen.append(time.monotonic())
            self.event.set()


async def _press_estop(tmp_path) -> dict:
    chan = f"mon-{uuid.uuid4().hex[:8]}"
    bus, obs_bus = make_bus("virtual", chan), make_bus("virtual", chan)
    listener = ModelListener(BusModel())
    observer = _Observer()
    notifiers = [can.Notifier(bus, [listener], timeout=0.05),
                 can.Notifier(obs_bus, [observer], timeout=0.05)]
    port = CommandPort(bus, listener, state_file=tmp_path / "operator.json")
    app = MonitorApp(listener, port, refresh_s=0.1)
    out: dict = {"pilot": [], "thread": []}
    try:
        async with app.run_test(size=(160, 60)) as pilot:
            # 25 s of paced bus time: on a loaded machine the presses and the wait for the
            # last confirming status frame outlasted 15 s, and the run had ended before it
            run = asyncio.create_task(asyncio.to_thread(
                run_hil, default_scenario(), duration_s=25.0, noise=True, channel=chan,
                operator=_paced([])))
            for _ in range(400):                  # until the robot runs, the plots filled
                await pilot.pause(0.05)
                s = listener.snapshot()
                if s.state == "RUNNING" and len(s.torque_cmd[0]) > 500:
                    break
            before = listener.snapshot()
            out["state_before"] = before.state
            out["rate_before"] = {r.name: r.rate_hz for r in before.streams}["torque_cmd_0"]
            updates_before = len(app.refresh_log)
            frames0, wall0 = before.frames, time.monotonic()
            keys = _InputThread(app._driver)
            for k in range(2 * PRESSES):
                observer.event.clear()
                n = len(observer.seen)
                t_press = time.monotonic()
                if k % 2 == 0:
                    await pilot.press("space")
                    path = "pilot"
                else:
                    keys.go.set()
                    path = "thread"
                assert await asyncio.to_thread(observer.event.wait, 2.0)
                out[path].append(observer.seen[n] - t_press)   # another node received it
                await pilot.pause(0.1)
            keys.stop = True
            keys.go.set()
            for _ in range(100):       # the next status frame (10 Hz of bus time) confirms
                await pilot.pause(0.05)
                c = listener.snapshot().command
                if c.confirmed is not None:
                    break
            await pilot.pause(0.3)                 # and a screen update shows it
            after = listener.snapshot()
            out["wall_rate"] = (after.frames - frames0) / (time.monotonic() - wall0)
            out["updates_while_pressing"] = len(app.refresh_log) - updates_before
            out["plotted"] = len(after.torque_cmd[0])
            out["command"] = after.command
            out["history"] = [e.text for e in after.history]
            out["drives"] = [d.state for d in after.drives]
            out["text"] = screen_text(app)
            out["result"] = await run
    finally:
        for n in notifiers:
            n.stop()
        bus.shutdown()
        obs_bus.shutdown()
    return out


@pytest.mark.slow
def test_estop_key_reaches_the_bus_within_50_ms_while_plotting(tmp_path) -> None:
    out = asyncio.run(_press_estop(tmp_path))
    for path in ("pilot", "thread"):
        lat = out[path]
        print(f"\nE-stop key ({path}) to the frame received by another node: "
              f"{', '.join(f'{x * 1e3:.1f}' for x in lat)} ms (max {max(lat) * 1e3:.1f} ms)")
        assert len(lat) == PRESSES
        assert max(lat) < 0.050
    print(f"{out['updates_while_pressing']} screen updates while pressing, "
          f"{out['plotted']} samples per plot, torque commands at {out['rate_before']:.0f} Hz "
          f"(bus time), {out['wall_rate']:.0f} frames per wall second")
    assert out["state_before"] == "RUNNING"
    assert out["rate_before"] > 400                     # a 500 Hz bus (bus time stamps)
    assert out["updates_while_pressing"] >= 5 and out["plotted"] > 500   # it was plotting
    c = out["command"]
    assert c.command == "estop" and c.state == "ESTOP" and c.confirmed is not None, \
        (c, "; ".join(out["history"]))
    assert "confirmed ESTOP" in out["text"]
    assert out["drives"] == ["ESTOP", "ESTOP"]
    assert out["result"].final_state == "estop"
