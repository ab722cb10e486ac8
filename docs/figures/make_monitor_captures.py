"""Text captures of the console for docs/monitor.md: a healthy run and a fault.

Each is a lock-step HIL run of the demo scenario recorded to a ``.log`` and replayed by
``firmware-py monitor --trace`` in tmux (160x60); ``tmux capture-pane -p`` is taken once
the screen shows the moment wanted. Writes ``docs/figures/monitor_healthy.txt``,
``docs/figures/monitor_fault.txt`` and, on the moteus demo (CAN FD servos,
``--config hil_bench/scenarios/hil_demo_moteus.toml``), ``monitor_moteus.txt`` (running)
and ``monitor_moteus_fault.txt`` (a motor-driver fault of servo 1). Usage:
``python docs/figures/make_monitor_captures.py [healthy|fault|moteus]``.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import can

from hil_bench.emulator.config import FaultEvent, FaultsConfig
from hil_bench.hil.run import run_hil
from hil_bench.hil.setup import default_scenario

HERE = Path(__file__).resolve().parent
MOTEUS = HERE.parents[1] / "hil_bench" / "scenarios" / "hil_demo_moteus.toml"


def _capture(frames: list[can.Message], wait_for: str, after_s: float, out: Path,
             config: Path | None = None) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "run.log"
        with can.Logger(str(path)) as log:
            for m in frames:
                log.on_message_received(m)
        exe = Path(sys.executable).with_name("firmware-py")
        extra = f" --config {config}" if config else ""
        session = f"capture-{uuid.uuid4().hex[:8]}"
        subprocess.run(["tmux", "new-session", "-d", "-s", session, "-x", "160", "-y", "60",
                        "-c", tmp, f"exec {exe} monitor --trace {path.name}{extra}"], check=True)
        try:
            screen = ""
            for _ in range(1200):
                time.sleep(0.1)
                screen = subprocess.run(["tmux", "capture-pane", "-p", "-t", session],
                                        capture_output=True, text=True).stdout
                if wait_for in screen:
                    break
            time.sleep(after_s)
            screen = subprocess.run(["tmux", "capture-pane", "-p", "-t", session],
                                    capture_output=True, text=True).stdout
        finally:
            subprocess.run(["tmux", "kill-session", "-t", session], capture_output=True)
    out.write_text("\n".join(line.rstrip() for line in screen.rstrip().splitlines()) + "\n")
    print(f"wrote {out}")


def main() -> None:
    only = sys.argv[1] if len(sys.argv) > 1 else None
    if only in (None, "healthy"):
        _healthy()
    if only in (None, "fault"):
        _fault()
    if only in (None, "moteus"):
        _moteus()


def _healthy() -> None:
    healthy = run_hil(default_scenario(), duration_s=8.0, noise=True, keep_frames=True)
    _capture(healthy.frames, "RUNNING", 4.0, HERE / "monitor_healthy.txt")


def _fault() -> None:
    faults = FaultsConfig(events=(FaultEvent(kind="corrupt_crc", target="imu", start_s=3.0),),
                          seed=3)
    faulted = run_hil(default_scenario(), duration_s=6.0, noise=True, faults=faults,
                      keep_frames=True)
    _capture(faulted.frames, "controller FAULT", 0.5, HERE / "monitor_fault.txt")



def _moteus() -> None:
    from hil_bench.hil.setup import scenario_with

    text = MOTEUS.read_text()
    run = run_hil(scenario_with({}, text), duration_s=6.0, noise=True, keep_frames=True)
    _capture(run.frames, "RUNNING", 3.0, HERE / "monitor_moteus.txt", MOTEUS)
    faulty = scenario_with({"moteus_emulator": {"faults": [
        {"kind": "motor_driver_fault", "node": 1, "start_s": 3.0}]}}, text)
    run = run_hil(faulty, duration_s=5.0, noise=True, keep_frames=True)
    _capture(run.frames, "controller FAULT", 0.5, HERE / "monitor_moteus_fault.txt", MOTEUS)

if __name__ == "__main__":
    main()
