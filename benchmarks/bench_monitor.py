"""Cost of the operator's console and proof that it only listens (JSON lines on stdout).

1. ``monitor_cpu``: a 500 Hz lock-step run (``--trace-seconds`` of plant time) is
   recorded to a candump-style ``.log``; ``firmware-py monitor --trace`` replays it at its
   own speed in a real terminal (tmux, 160x60), and the console process's CPU time
   (``utime + stime`` of ``/proc/PID/stat``, all its threads) is divided by the wall time
   over ``--seconds`` once it has started. ``frames_per_s`` is what the console counted
   (its "frames N" on the screen, read with capture-pane) against the trace's own rate:
   it kept up when they agree. Reading the text log costs more than receiving from
   SocketCAN, so this is an upper bound of the cost on the robot.
2. ``lockstep_same_frames``: the same lock-step run with and without the console attached
   (its own bus handle on the channel, a Notifier thread): frame digests (id, DLC,
   payload, stamp) equal, and the console saw every frame.
3. ``realtime_with_without``: real-time runs (``--realtime-seconds``) with and without the
   console: real-time frames are not bit-comparable between any two runs (the loop's
   timing differs), so this compares the controller's torque-frame intervals (p50, p99,
   max) and the frames per second the emulator received. The console's model runs in
   the run's own process here (on the robot it is a process of its own), so this is the
   harder case for the controller's thread.

``--baseline DIR`` runs the CPU case side by side: the same recorded trace replayed by
the console of this tree and by the console of the source tree ``DIR`` (another
checkout, put first on ``PYTHONPATH`` of its console), alternating, ``--repeat`` times
each; one JSON line per console run with ``tree`` naming the side.

Run: ``python benchmarks/bench_monitor.py [--seconds 10] [--trace-seconds 30]
[--refresh 0.25] [--baseline DIR --repeat 2]``. The machine is shared; CPU and timing
figures are noisy, the frame comparison is exact.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import can
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from monitor_runs import digest, run  # noqa: E402

import can_protocol as cp  # noqa: E402

_TICKS = os.sysconf("SC_CLK_TCK")
_HERE = Path(__file__).resolve().parent


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / _TICKS      # utime, stime


def _console_pid(session: str) -> int:
    pid = int(subprocess.run(["tmux", "display", "-p", "-t", session, "#{pane_pid}"],
                             capture_output=True, text=True, check=True).stdout)
    for _ in range(50):                     # the pane's shell may exec or fork the console
        if b"monitor" in Path(f"/proc/{pid}/cmdline").read_bytes():
            return pid
        kids = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
        if kids:
            pid = int(kids[0])
        else:
            time.sleep(0.1)
    raise RuntimeError("console process not found")


def _frames_on_screen(session: str) -> int | None:
    screen = subprocess.run(["tmux", "capture-pane", "-p", "-t", session],
                            capture_output=True, text=True).stdout
    m = re.search(r"frames (\d+)", screen)
    return int(m.group(1)) if m else None


def monitor_cpu(seconds: float, trace_seconds: float, refresh_s: float = 0.25,
                baseline: str | None = None, repeat: int = 1) -> list[dict]:
    if shutil.which("tmux") is None:
        return [{"name": "monitor_cpu", "error": "tmux is not installed"}]
    res, _ = run(trace_seconds, monitor=False)
    trees = [("this", None)] + ([("baseline", str(Path(baseline).resolve()))]
                                if baseline else [])
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "run.log"
        with can.Logger(str(path)) as log:
            for m in res.frames:
                log.on_message_received(m)
        for _ in range(repeat):
            for tree, src in trees:
                row = _console_cpu(path, res.frames, seconds, refresh_s, src)
                out.append(row | {"tree": tree, "source": src or str(_HERE.parent)})
    return out


def _console_cpu(path: Path, frames: list[can.Message], seconds: float, refresh_s: float,
                 source: str | None) -> dict:
    """CPU share of one console replaying ``path`` in tmux (``source``: the tree to run
    it from, None this one)."""
    span = frames[-1].timestamp - frames[0].timestamp
    trace_rate = len(frames) / span
    exe = Path(sys.executable).with_name("firmware-py")
    env = f"env PYTHONPATH={source} " if source else ""
    session = f"bench-monitor-{uuid.uuid4().hex[:8]}"
    subprocess.run(["tmux", "new-session", "-d", "-s", session, "-x", "160", "-y", "60",
                    f"exec {env}{exe} monitor --trace {path} --refresh {refresh_s}"],
                   check=True)
    try:
        pid = _console_pid(session)
        for _ in range(600):                # started: frames counted on the screen
            time.sleep(0.1)
            if (_frames_on_screen(session) or 0) > 0:
                break
        time.sleep(1.0)
        c0, w0, f0 = _cpu_s(pid), time.monotonic(), _frames_on_screen(session)
        time.sleep(min(seconds, span - 3.0))
        c1, w1, f1 = _cpu_s(pid), time.monotonic(), _frames_on_screen(session)
    finally:
        subprocess.run(["tmux", "kill-session", "-t", session], capture_output=True)
    return {"name": "monitor_cpu", "bus_rate_hz": 500, "trace_frames_per_s": trace_rate,
            "frames_per_s": (f1 - f0) / (w1 - w0) if f0 is not None and f1 else None,
            "cpu_share_of_one_core": (c1 - c0) / (w1 - w0), "wall_s": w1 - w0,
            "refresh_s": refresh_s,
            "goal": "< 0.30"}


def lockstep_same(seconds: float) -> dict:
    bare, _ = run(seconds, monitor=False)
    watched, model = run(seconds, monitor=True)
    return {"name": "lockstep_same_frames", "frames": len(bare.frames),
            "digest_equal": digest(bare.frames) == digest(watched.frames),
            "console_saw_all": model.frames == len(watched.frames)}


def _intervals(frames: list[can.Message]) -> dict:
    fid = cp.frame_id(cp.BusConfig(), cp.Function.TORQUE_CMD, cp.BusConfig().motors[0])
    t = np.array([m.timestamp for m in frames if m.arbitration_id == fid])
    dt = np.diff(t) * 1e3
    span = frames[-1].timestamp - frames[0].timestamp
    return {"torque_interval_ms_p50": float(np.percentile(dt, 50)),
            "torque_interval_ms_p99": float(np.percentile(dt, 99)),
            "torque_interval_ms_max": float(dt.max()), "frames_per_s": len(frames) / span}


def realtime_with_without(seconds: float) -> dict:
    out = {"name": "realtime_with_without"}
    for key, monitor in (("without", False), ("with", True)):
        res, model = run(seconds, monitor=monitor, realtime=True)
        out[key] = _intervals(res.frames) | {"final_state": res.final_state}
        if model is not None:
            out[key]["console_frames_per_s"] = model.frames / seconds
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="CPU sampling time [s]")
    ap.add_argument("--trace-seconds", type=float, default=30.0)
    ap.add_argument("--lockstep-seconds", type=float, default=2.0)
    ap.add_argument("--realtime-seconds", type=float, default=3.0)
    ap.add_argument("--refresh", type=float, default=0.25, help="console screen update [s]")
    ap.add_argument("--only", choices=["cpu", "lockstep", "realtime"])
    ap.add_argument("--baseline", metavar="DIR",
                    help="source tree of a second console to run side by side (CPU case)")
    ap.add_argument("--repeat", type=int, default=1, help="CPU runs per tree")
    args = ap.parse_args()
    cases = {"cpu": lambda: monitor_cpu(args.seconds, args.trace_seconds, args.refresh,
                                        args.baseline, args.repeat),
             "lockstep": lambda: [lockstep_same(args.lockstep_seconds)],
             "realtime": lambda: [realtime_with_without(args.realtime_seconds)]}
    for name, case in cases.items():
        if args.only in (None, name):
            for row in case():
                print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
