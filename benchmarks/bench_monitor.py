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
3. ``realtime_processes``: the real-time pair as a user runs it, three processes on one
   bus (``hil-bench emulate --realtime``, ``firmware-py run --realtime --record``, and
   ``firmware-py monitor`` in tmux, on python-can's ``udp_multicast``:
   ``benchmarks/realtime_processes.py``), ``--runs`` runs with the console and as many
   without, alternating, ``--realtime-seconds`` of controller loop each. Real-time frames
   are not bit-comparable between two runs, so each JSON line gives the controller's own
   frames from its trace: counts per function, torque-frame interval p50/p99/max, the
   overruns and loop jitter its status frames carried, whether it ran and its state at
   the end; with the console, the frames the console counted (its screen) and its CPU
   share. ``--plant-hz`` lowers the emulator's plant rate (its real-time tick) as the
   SocketCAN guest case does. ``--fifo P`` (default 80, the deployment's) adds as many
   runs again, with and without the console, with the controller under SCHED_FIFO
   priority P (``[runtime] sched_fifo_priority`` in the scenario the bench writes); the
   four sides take turns, each round in another order. The console runs at its default
   ``--nice`` (10; ``console_nice`` says what it was). A last line summarises each side.

``--baseline DIR`` runs the CPU case side by side: the same recorded trace replayed by
the console of this tree and by the console of the source tree ``DIR`` (another
checkout, put first on ``PYTHONPATH`` of its console), alternating, ``--repeat`` times
each; one JSON line per console run with ``tree`` naming the side.

Run: ``python benchmarks/bench_monitor.py [--seconds 10] [--trace-seconds 30]
[--refresh 0.25] [--baseline DIR --repeat 2] [--only realtime --runs 3
--realtime-seconds 10 --plant-hz 500 --fifo 80]``. The machine is shared; CPU and timing
figures are noisy, the frame comparison is exact.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import can

sys.path.insert(0, str(Path(__file__).resolve().parent))
from monitor_runs import digest, run  # noqa: E402
from realtime_processes import (  # noqa: E402
    cpu_s,
    frames_on_screen,
    have_tmux,
    pair_run,
    pane_process,
    udp_multicast_available,
)

from hil_bench.hil.setup import DEFAULT_SCENARIO_PATH  # noqa: E402

_HERE = Path(__file__).resolve().parent


def monitor_cpu(seconds: float, trace_seconds: float, refresh_s: float = 0.25,
                baseline: str | None = None, repeat: int = 1) -> list[dict]:
    if not have_tmux():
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
        pid = pane_process(session)
        for _ in range(600):                # started: frames counted on the screen
            time.sleep(0.1)
            if (frames_on_screen(session) or 0) > 0:
                break
        time.sleep(1.0)
        c0, w0, f0 = cpu_s(pid), time.monotonic(), frames_on_screen(session)
        time.sleep(min(seconds, span - 3.0))
        c1, w1, f1 = cpu_s(pid), time.monotonic(), frames_on_screen(session)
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


def _with_fifo(text: str, priority: int) -> str:
    """The scenario with ``[runtime] sched_fifo_priority`` set (the deployment's; 0: the
    default scheduler, whatever the shipped scenario asks)."""
    text = re.sub(r"(?m)^sched_fifo_priority = .*\n", "", text)
    text, n = re.subn(r"(?m)^\[runtime\]$", f"[runtime]\nsched_fifo_priority = {priority}",
                      text)
    assert n == 1, "the demo scenario has no [runtime] table"
    return text


def realtime_processes(seconds: float, runs: int, plant_hz: float | None,
                       refresh_s: float, fifo: int = 0, emulator_fifo: int = 0) -> list[dict]:
    """Alternating runs of the three processes with and without the console; with
    ``fifo`` > 0 as many again with the controller under SCHED_FIFO at that priority,
    and with ``emulator_fifo`` > 0 the emulator too in those runs (``chrt -f``)."""
    if not have_tmux():
        return [{"name": "realtime_processes", "error": "tmux is not installed"}]
    if not udp_multicast_available():
        return [{"name": "realtime_processes", "error": "udp_multicast does not work here"}]
    text = DEFAULT_SCENARIO_PATH.read_text()
    if plant_hz is not None:
        text, n = re.subn(r"(?m)^plant_hz = .*$", f"plant_hz = {plant_hz}", text)
        assert n == 1, "the demo scenario has no plant_hz line"
    schedules = {"default": _with_fifo(text, 0)} | ({f"fifo{fifo}": _with_fifo(text, fifo)}
                                                   if fifo else {})
    sides = [(sched, monitor) for sched in schedules for monitor in (False, True)]
    rows: list[dict] = []
    with tempfile.TemporaryDirectory() as tmp:
        configs = {}
        for sched, body in schedules.items():
            configs[sched] = Path(tmp) / f"realtime-{sched}.toml"
            configs[sched].write_text(body)
        for k in range(runs):
            # each round in another order, so that no side always follows the same one
            for sched, monitor in sides[k % len(sides):] + sides[:k % len(sides)]:
                row = {"name": "realtime_processes", "run": k, "plant_hz": plant_hz,
                       "schedule": sched, "load_avg_1min": os.getloadavg()[0]}
                prefix = (("chrt", "-f", str(emulator_fifo))
                          if emulator_fifo and sched != "default" else ())
                row["emulator_fifo"] = emulator_fifo if prefix else 0
                row |= pair_run(configs[sched], seconds, monitor, Path(tmp),
                                refresh_s=refresh_s, emulator_prefix=prefix)
                print(json.dumps(row), flush=True)
                rows.append(row)
    keys = ("torque_interval_ms_p50", "torque_interval_ms_p99", "torque_interval_ms_max",
            "overruns_per_s", "status_jitter_max_us_p50", "torque_frames_per_s",
            "armed", "final_state", "final_fault", "fault_after_last_rx_s", "controller_faults",
            "controller_hardening")
    summary: dict = {"name": "realtime_processes_summary", "runs_per_side": runs}
    for sched, monitor in sides:
        mine = [r for r in rows if r["monitor"] is monitor and r["schedule"] == sched]
        side = summary[f"{sched}_{'with' if monitor else 'without'}"] = {
            key: [r.get(key) for r in mine] for key in keys}
        if monitor:
            for key in ("console_frames", "trace_frames", "console_cpu_share",
                        "console_nice"):
                side[key] = [r.get(key) for r in mine]
    return [summary]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="CPU sampling time [s]")
    ap.add_argument("--trace-seconds", type=float, default=30.0)
    ap.add_argument("--lockstep-seconds", type=float, default=2.0)
    ap.add_argument("--realtime-seconds", type=float, default=10.0,
                    help="controller loop time per real-time run [s]")
    ap.add_argument("--runs", type=int, default=3, help="real-time runs per side")
    ap.add_argument("--plant-hz", type=float, default=500.0,
                    help="emulator plant rate in the real-time runs (0: the demo's)")
    ap.add_argument("--refresh", type=float, default=0.25, help="console screen update [s]")
    ap.add_argument("--fifo", type=int, default=80, metavar="P",
                    help="real-time case: as many runs again with the controller under "
                         "SCHED_FIFO priority P ([runtime] sched_fifo_priority; default 80, "
                         "the deployment's; 0: none)")
    ap.add_argument("--emulator-fifo", type=int, default=0, metavar="P",
                    help="real-time case: the emulator under SCHED_FIFO priority P (chrt -f) "
                         "in the --fifo runs (it stands for the robot's own sensors)")
    ap.add_argument("--only", choices=["cpu", "lockstep", "realtime"])
    ap.add_argument("--baseline", metavar="DIR",
                    help="source tree of a second console to run side by side (CPU case)")
    ap.add_argument("--repeat", type=int, default=1, help="CPU runs per tree")
    args = ap.parse_args()
    cases = {"cpu": lambda: monitor_cpu(args.seconds, args.trace_seconds, args.refresh,
                                        args.baseline, args.repeat),
             "lockstep": lambda: [lockstep_same(args.lockstep_seconds)],
             "realtime": lambda: realtime_processes(args.realtime_seconds, args.runs,
                                                    args.plant_hz or None, args.refresh,
                                                    args.fifo, args.emulator_fifo)}
    for name, case in cases.items():
        if args.only in (None, name):
            for row in case():
                print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
