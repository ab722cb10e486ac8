"""A recorded trace replayed into the console at its own speed (headless), and the real
screen in a terminal: ``firmware-py monitor --trace`` in tmux, read with capture-pane."""

from __future__ import annotations

import asyncio
import os
import shutil
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

from firmware_py.monitor.app import MonitorApp
from firmware_py.monitor.listener import ModelListener, TraceFeeder
from firmware_py.monitor.model import BusModel
from tests.monitor.helpers import screen_text, synthetic_trace

SPAN_S = 1.0


async def _replay(path: Path) -> dict:
    listener = ModelListener(BusModel())
    app = MonitorApp(listener, None, refresh_s=0.1, source=f"trace {path.name}")
    async with app.run_test(size=(160, 60)) as pilot:
        t0 = time.monotonic()
        feeder = TraceFeeder(path, listener).start()
        while not feeder.done.is_set():
            await pilot.pause(0.05)
        wall = time.monotonic() - t0
        with listener.lock:            # rates as of the trace's last frame
            at_end = listener.model.snapshot(listener.model.last_wall)
        await pilot.pause(0.3)
        await pilot.press("space")                 # no bus in a replay: nothing is sent
        await pilot.pause(0.1)
        return {"wall": wall, "sent": feeder.sent, "snap": listener.snapshot(),
                "text": screen_text(app), "error": listener.error, "at_end": at_end}


def test_a_trace_replays_into_the_console_at_its_own_speed(tmp_path) -> None:
    path = tmp_path / "run.log"
    n = synthetic_trace(path, SPAN_S)
    out = asyncio.run(_replay(path))
    s = out["snap"]
    assert out["error"] is None
    assert out["sent"] == n and s.frames == n
    assert 0.9 * SPAN_S <= out["wall"] <= SPAN_S + 2.0      # the recorded spacing
    assert s.state == "FAULT" and s.fault == "SENSOR_STALE (IMU_GYRO)"
    rows = {r.name: r for r in out["at_end"].streams}
    assert rows["imu_gyro"].rejected == 1 and rows["imu_gyro"].last_reject == "crc"
    assert rows["encoder_0"].rate_hz == pytest.approx(500.0, rel=1e-3)
    assert s.command is None                                   # the space key sent nothing
    for text in ("FAULT", "SENSOR_STALE (IMU_GYRO)", "trace replay: commands off",
                 "imu_gyro", "motor 0 (node 2)"):
        assert text in out["text"]


def test_trace_feeder_refuses_a_missing_file(tmp_path) -> None:
    with pytest.raises(FileNotFoundError, match="does not exist"):
        TraceFeeder(tmp_path / "nope.log", ModelListener(BusModel()))


@pytest.mark.skipif(shutil.which("tmux") is None,
                    reason="tmux is not installed (.ci/run installs it)")
def test_the_real_screen_in_tmux(tmp_path) -> None:
    path = tmp_path / "run.log"
    synthetic_trace(path, SPAN_S)
    exe = Path(sys.executable).with_name("firmware-py")
    session = f"monitor-{uuid.uuid4().hex[:8]}"
    env = {**os.environ, "TERM": "xterm-256color"}
    subprocess.run(["tmux", "new-session", "-d", "-s", session, "-x", "160", "-y", "60",
                    f"{exe} monitor --trace {path}"], check=True, env=env)
    screen = ""
    try:
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:
            time.sleep(0.5)
            screen = subprocess.run(["tmux", "capture-pane", "-p", "-t", session],
                                    capture_output=True, text=True).stdout
            if "SENSOR_STALE (IMU_GYRO)" in screen and "controller FAULT" in screen:
                break
        out = os.environ.get("MONITOR_CAPTURE")
        if out:
            Path(out).write_text(screen)
        subprocess.run(["tmux", "send-keys", "-t", session, "q"], check=False)
    finally:
        time.sleep(0.5)
        subprocess.run(["tmux", "kill-session", "-t", session], check=False,
                       capture_output=True)
    for text in ("controller", "FAULT", "SENSOR_STALE (IMU_GYRO)", "imu_gyro", "encoder_0",
                 "torque cmd 0", "trace replay: commands off", "E2E rej"):
        assert text in screen, f"{text!r} not on the screen:\n{screen}"


def test_cli_refuses_bad_arguments(tmp_path, capsys) -> None:
    from firmware_py.cli import main

    # --nice 0: this test runs in pytest's own process, whose priority stays as it is
    assert main(["monitor", "--trace", str(tmp_path / "nope.log"), "--nice", "0"]) == 2
    assert "no such trace file" in capsys.readouterr().err
    assert main(["monitor", "--trace", str(tmp_path / "x.log"), "--refresh", "0"]) == 2
    assert "must be > 0" in capsys.readouterr().err
    assert main(["monitor", "--trace", str(tmp_path / "x.log"), "--nice", "20"]) == 2
    assert "--nice must be in [0, 19], got 20" in capsys.readouterr().err
