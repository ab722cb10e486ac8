"""Real-time soak: the controller and the emulator as separate processes for minutes,
and repeated ``hil-bench demo --realtime`` runs.

    python benchmarks/bench_soak.py pair [--seconds 600] [--schedule default fifo]
                                         [--neighbour off on] [--collector frozen python]
    python benchmarks/bench_soak.py demo [--runs 10] [--collector frozen python]
                                         [--schedule default fifo] [--steal]
    python benchmarks/bench_soak.py floor [--seconds 60] [--schedule default fifo]

``pair``: ``hil-bench emulate --realtime`` and ``firmware-py run --realtime --record`` on
python-can's ``udp_multicast`` bus (``benchmarks/realtime_processes.py``), one run per
combination of the schedule (``default``; ``fifo``: the controller under SCHED_FIFO 80
as docs/deploy.md sets it, the emulator, which stands for the robot's sensors, under
``chrt -f 70``), a CPU-loading neighbour (``on``: one process spinning on a core at the
default priority) and the collector policy (``[runtime] collector``). Per run one JSON
line: the torque-frame intervals of the controller's trace (p50, p99, p99.9, max and a
histogram), overruns and pauses its status frames and log reported, the collector's
passes while RUNNING and the longest, the controller's faults, and its resident memory
sampled every second with the slope of a straight-line fit after the first 30 s [MB/h],
and each torque-frame gap over 8 ms set against the hypervisor's steal (as ``demo
--steal`` below).

``demo``: ``hil-bench demo --realtime`` ``--runs`` times (controller and emulator in one
process): ``--schedule shipped`` (the default) with the shipped scenario's own
``[runtime]`` (SCHED_FIFO 50 and ``mlockall``, which the demo applies to its controller
and emulator threads while the robot is driven), ``default`` at the default scheduler,
``fifo`` with ``sched_fifo_priority = 80``. Per run: whether it
completed, its fault, rms tail error, the longest gap between torque frames in its
trace; with ``--steal``, each gap over 8 ms in the torque or gyro stream set against the
hypervisor's ``steal`` (a sampler process under ``chrt -f 60`` reads every CPU's steal
counter of /proc/stat every 2 ms): how many of the gaps had the counter move within
10 ms of them, and how many would by chance (the fraction of the run's windows of the
same length that contain a move).

``floor``: what the machine itself allows, the reference for the two above: a bare Python
loop (no bus, no controller) that sleeps to absolute 2 ms deadlines for ``--seconds``,
at the default scheduler and under ``chrt -f 80``; how late it woke (p50, p99, p99.9,
max, the histogram) and the CPU time the hypervisor took from this machine meanwhile
(``steal`` of /proc/stat, where the machine is a virtual one).

``pair --relaxed`` raises the fault thresholds (stale sensors, overruns, E2E rejections,
the drives' watchdog) so that the robot stays RUNNING on a loaded machine: a soak for the
memory figures, whose timing figures are then not the deployment's.

Timing figures depend on the machine and on what else runs: state them with the load.
"""

from __future__ import annotations

import argparse
import itertools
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
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from realtime_processes import (  # noqa: E402
    _BIN,
    GROUP,
    _stop,
    controller_figures,
    udp_multicast_available,
)

import can_protocol as cp  # noqa: E402

DEMO = ROOT / "hil_bench" / "scenarios" / "hil_demo.toml"
EDGES_MS = (2.5, 3.0, 4.0, 6.0, 10.0, 50.0)


#: ``--relaxed``: fault thresholds a loaded machine does not trip, for a soak that measures
#: memory, not timing (the robot stays RUNNING however late the frames come)
RELAXED_RUNTIME = ("stale_periods = 500\noverrun_limit = 1000000\ne2e_reject_limit = 1000\n"
                   "motor_heartbeat_timeout_s = 2.0")


def scenario_text(schedule: str, collector: str, relaxed: bool = False) -> str:
    """The demo scenario with the run's ``[runtime]`` settings."""
    # the shipped demo's own hardening is replaced by the run's schedule ("shipped": kept)
    text = DEMO.read_text()
    extra = f'collector = "{collector}"'
    if schedule != "shipped":
        text = re.sub(r"(?m)^(sched_fifo_priority|mlockall) = .*\n", "", text)
    if schedule == "fifo":
        extra += "\nsched_fifo_priority = 80\nmlockall = true"
    elif schedule == "default":
        extra += "\nsched_fifo_priority = 0\nmlockall = false"
    if relaxed:
        extra += "\n" + RELAXED_RUNTIME
        text, n = re.subn(r"(?m)^watchdog_s = .*$", "watchdog_s = 1.0", text)
        if n != 1:
            raise SystemExit(f"{DEMO} has no [motors] watchdog_s line")
    text, n = re.subn(r"(?m)^\[runtime\]$", f"[runtime]\n{extra}", text)
    if n != 1:
        raise SystemExit(f"{DEMO} has no [runtime] table")
    return text


def rss_mb(pid: int) -> float | None:
    """Resident memory of a process [MB] (VmRSS), None once it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except (FileNotFoundError, ProcessLookupError):
        return None
    return None


def torque_stamps(trace: Path) -> np.ndarray:
    """Wall-clock stamps [s] of the controller's torque frames to motor 0, as it recorded
    them."""
    cfg = cp.BusConfig()
    torque_id = cp.frame_id(cfg, cp.Function.TORQUE_CMD, cfg.motors[0])
    return np.array([m.timestamp for m in can.LogReader(str(trace))
                     if not m.is_rx and m.arbitration_id == torque_id])


def torque_intervals_ms(trace: Path) -> np.ndarray:
    """Intervals between the controller's torque frames to motor 0, as it recorded them."""
    return np.diff(torque_stamps(trace)) * 1e3


def histogram(dt_ms: np.ndarray) -> dict[str, int]:
    """Counts of intervals per bucket (edges ``EDGES_MS``)."""
    out: dict[str, int] = {}
    lo = 0.0
    for hi in EDGES_MS:
        out[f"<{hi:g}ms"] = int(((dt_ms >= lo) & (dt_ms < hi)).sum())
        lo = hi
    out[f">={EDGES_MS[-1]:g}ms"] = int((dt_ms >= lo).sum())
    return out


def rss_slope_mb_per_h(samples: list[tuple[float, float]], skip_s: float = 30.0) -> float | None:
    """Slope of a least-squares line through (time, RSS) after ``skip_s`` [MB/h]."""
    pts = np.array([(t, r) for t, r in samples if t >= skip_s])
    if len(pts) < 10:
        return None
    return float(np.polyfit(pts[:, 0], pts[:, 1], 1)[0] * 3600.0)


def pair_run(config: Path, seconds: float, schedule: str, neighbour: bool,
             workdir: Path) -> dict:
    """One soak of the controller and emulator processes; its figures."""
    port = 43200 + (uuid.uuid4().int % 800)
    bus = ["--interface", "udp_multicast", "--channel", f"{GROUP}:{port}"]
    tag = uuid.uuid4().hex[:8]
    trace, ctl_log, emu_log = (workdir / f"ctl-{tag}.log", workdir / f"ctl-{tag}.txt",
                               workdir / f"emu-{tag}.txt")
    prefix = ("chrt", "-f", "70") if schedule == "fifo" else ()
    spinner = None
    if neighbour:
        spinner = subprocess.Popen([sys.executable, "-c",
                                    "import time\nend = time.monotonic() + %f\n"
                                    "while time.monotonic() < end: pass" % (seconds + 90.0)])
    with open(emu_log, "w") as emu_out, open(ctl_log, "w") as ctl_out:
        emu = subprocess.Popen([*prefix, str(_BIN / "hil-bench"), "-v", "emulate", "--config",
                                str(config), "--realtime", *bus, "--duration",
                                str(seconds + 120.0), "--startup-timeout",
                                str(seconds + 120.0)], stdout=emu_out,
                               stderr=subprocess.STDOUT)
        samples: list[tuple[float, float]] = []
        sampler = steal_sampler(seconds + 120.0)
        try:
            ctl = subprocess.Popen([str(_BIN / "firmware-py"), "-v", "run", "--config",
                                    str(config), "--realtime", *bus, "--duration",
                                    str(seconds), "--record", str(trace)], stdout=ctl_out,
                                   stderr=subprocess.STDOUT)
            t0 = time.monotonic()
            while ctl.poll() is None:
                r = rss_mb(ctl.pid)
                if r is not None:
                    samples.append((time.monotonic() - t0, r))
                time.sleep(1.0)
            rc = ctl.returncode
        finally:
            _stop(emu)
            if spinner is not None:
                spinner.kill()
                spinner.wait()
            sampler.terminate()
            moves = np.array([float(x) for x in sampler.communicate()[0].split()])
    text = ctl_log.read_text()
    row: dict = {"controller_rc": rc,
                 "controller_faults": re.findall(r"fault: (\S+) \(state (\w+)\)", text)}
    m = re.search(r"\(hardening: ([^)]*)\)", text)
    row["controller_hardening"] = m[1] if m else None
    m = re.search(r"overruns (\d+), pauses (\d+) \(max ([\d.]+) ms\), collector passes "
                  r"(\d+)/(\d+)/(\d+) \(while running (\d+), max (\d+) us\)", text)
    if m:
        row |= {"loop_overruns": int(m[1]), "loop_pauses": int(m[2]),
                "loop_pause_max_ms": float(m[3]),
                "gc_passes": [int(m[4]), int(m[5]), int(m[6])],
                "gc_running_passes": int(m[7]), "gc_running_pause_max_us": int(m[8])}
    said = emu_log.read_text()
    m = re.search(r"collector passes (\d+)/(\d+)/(\d+), longest (\d+) us, while the robot "
                  r"ran (\d+) \(longest (\d+) us\)", said)
    if m:
        row |= {"emulator_gc_passes": [int(m[1]), int(m[2]), int(m[3])],
                "emulator_gc_running_pause_max_us": int(m[6])}
    figures = controller_figures(trace)
    row |= {k: figures.get(k) for k in ("final_state", "final_fault", "ran", "overruns",
                                         "fault_after_last_rx_s", "status_jitter_max_us_max")}
    stamps = torque_stamps(trace)
    dt = np.diff(stamps) * 1e3
    if len(dt) > 1:
        row["steal_moves"] = int(len(moves))
        row["torque_gaps_over_8ms"] = gaps_against_steal(stamps, moves)
    if len(dt):
        row |= {"torque_frames": int(len(dt) + 1),
                "torque_interval_ms_p50": round(float(np.percentile(dt, 50)), 3),
                "torque_interval_ms_p99": round(float(np.percentile(dt, 99)), 3),
                "torque_interval_ms_p999": round(float(np.percentile(dt, 99.9)), 3),
                "torque_interval_ms_max": round(float(dt.max()), 3),
                "torque_interval_histogram": histogram(dt)}
    settled = [(t, r) for t, r in samples if t >= 30.0]
    if settled:
        row |= {"rss_mb_start": round(settled[0][1], 1), "rss_mb_end": round(settled[-1][1], 1),
                "rss_mb_max": round(max(r for _, r in settled), 1),
                "rss_slope_mb_per_h": (None if (s := rss_slope_mb_per_h(samples)) is None
                                       else round(s, 2))}
    return row


def pair(args: argparse.Namespace) -> None:
    if not udp_multicast_available():
        print(json.dumps({"name": "soak_pair", "error": "udp_multicast does not work here"}))
        return
    with tempfile.TemporaryDirectory(dir=args.workdir) as tmp:
        for schedule, neighbour, collector in itertools.product(
                args.schedule, args.neighbour, args.collector):
            config = Path(tmp) / f"soak-{schedule}-{collector}.toml"
            config.write_text(scenario_text(schedule, collector, args.relaxed))
            row = {"name": "soak_pair", "seconds": args.seconds, "schedule": schedule,
                   "neighbour": neighbour, "collector": collector, "relaxed": args.relaxed,
                   "load_avg_1min": round(os.getloadavg()[0], 2)}
            row |= pair_run(config, args.seconds, schedule, neighbour == "on", Path(tmp))
            print(json.dumps(row), flush=True)


STEAL_LOOP = """
import sys, time
end, prev = time.time() + float(sys.argv[1]), None
while time.time() < end:
    with open('/proc/stat') as f:
        steal = [int(line.split()[8]) for line in f if line.startswith('cpu') and line[3] != ' ']
    if prev is not None and steal != prev:
        print(repr(time.time()), flush=True)
    prev = steal
    time.sleep(0.002)
"""


def steal_sampler(seconds: float) -> subprocess.Popen:
    """A process (under SCHED_FIFO 60, above the demo) that prints, for ``seconds`` or
    until stopped, a line with the wall-clock time at which any CPU's steal counter
    moved."""
    return subprocess.Popen(["chrt", "-f", "60", sys.executable, "-c", STEAL_LOOP,
                             str(seconds)], stdout=subprocess.PIPE, text=True)


def gaps_against_steal(stamps: np.ndarray, moves: np.ndarray, over_s: float = 0.008,
                       margin_s: float = 0.010) -> dict:
    """Gaps longer than ``over_s`` between consecutive ``stamps`` [s, wall clock], how many
    had a steal move within ``margin_s`` of them, and how many would by chance: for each
    gap, the fraction of the run's windows of its widened length that hold a move."""
    d = np.diff(stamps)
    idx = np.nonzero(d > over_s)[0]
    t0, t1 = stamps[0], stamps[-1]
    span = max(t1 - t0, 1e-9)
    inside = moves[(moves >= t0) & (moves <= t1)]
    hit, chance = 0, 0.0
    for k in idx:
        a, b = stamps[k] - margin_s, stamps[k + 1] + margin_s
        hit += bool(np.any((moves >= a) & (moves <= b)))
        width = b - a
        # windows [x, x + width] over the run that contain at least one move
        covered = np.clip(np.minimum(inside, t1 - width) - np.maximum(inside - width, t0), 0,
                          None)
        chance += min(1.0, float(np.sum(covered)) / max(span - width, 1e-9))
    return {"gaps": int(len(idx)), "with_steal": hit, "by_chance": round(chance, 2),
            "longest_ms": round(float(d.max()) * 1e3, 3) if len(d) else None}


def demo(args: argparse.Namespace) -> None:
    rows = []
    cfg = cp.BusConfig()
    torque_id = cp.frame_id(cfg, cp.Function.TORQUE_CMD, cfg.motors[0])
    gyro_id = cp.frame_id(cfg, cp.Function.IMU_GYRO, cfg.imu)
    with tempfile.TemporaryDirectory() as tmp:
        for k, schedule, collector in itertools.product(range(args.runs), args.schedule,
                                                        args.collector):
            config = Path(tmp) / f"demo-{schedule}-{collector}.toml"
            config.write_text(scenario_text(schedule, collector))
            out = Path(tmp) / f"demo-{schedule}-{collector}-{k}"
            load = os.getloadavg()[0]
            sampler = steal_sampler(120.0) if args.steal else None
            proc = subprocess.run([str(_BIN / "hil-bench"), "demo", "--realtime",
                                   "--config", str(config), "--out", str(out)],
                                  capture_output=True, text=True, timeout=600)
            row: dict = {"name": "soak_demo", "run": k, "schedule": schedule,
                         "collector": collector, "rc": proc.returncode,
                         "load_avg_1min": round(load, 2)}
            moves = np.zeros(0)
            if sampler is not None:
                sampler.terminate()
                lines = sampler.communicate()[0].split()
                moves = np.array([float(x) for x in lines])
            metrics = out / "metrics.json"
            if metrics.exists():
                m = json.loads(metrics.read_text())
                row |= {key: m.get(key) for key in ("completed", "fault_reason",
                                                   "rms_e_tail")}
            trace = out / "trace.log"
            if trace.exists():
                stamps: dict[int, list[float]] = {torque_id: [], gyro_id: []}
                for msg in can.LogReader(str(trace)):
                    if msg.arbitration_id in stamps:
                        stamps[msg.arbitration_id].append(msg.timestamp)
                torque = np.array(stamps[torque_id])
                dt = np.diff(torque) * 1e3
                if len(dt):
                    row |= {"torque_gap_ms_max": round(float(dt.max()), 3),
                            "torque_gap_ms_p999": round(float(np.percentile(dt, 99.9)), 3)}
                if args.steal:
                    row["steal_moves"] = int(len(moves))
                    for name, fid in (("torque", torque_id), ("gyro", gyro_id)):
                        if len(stamps[fid]) > 1:
                            row[f"{name}_gaps_over_8ms"] = gaps_against_steal(
                                np.array(stamps[fid]), moves)
            print(json.dumps(row), flush=True)
            rows.append(row)
    for schedule, collector in itertools.product(args.schedule, args.collector):
        mine = [r for r in rows if r["collector"] == collector and r["schedule"] == schedule]
        print(json.dumps({"name": "soak_demo_summary", "schedule": schedule,
                          "collector": collector, "runs": len(mine),
                          "completed": sum(bool(r.get("completed")) for r in mine),
                          "faults": [r.get("fault_reason") for r in mine
                                     if not r.get("completed")],
                          "torque_gap_ms_max": max((r.get("torque_gap_ms_max", 0.0)
                                                    for r in mine), default=None)}),
              flush=True)


FLOOR_LOOP = """
import json, sys, time
import numpy as np
T, n = 0.002, int(float(sys.argv[1]) / 0.002)
late = np.zeros(n)
t0 = time.monotonic()
for k in range(n):
    deadline = t0 + (k + 1) * T
    time.sleep(max(0.0, deadline - time.monotonic()))
    late[k] = time.monotonic() - deadline
print(json.dumps(late.tolist()))
"""


def steal_jiffies() -> int:
    """Total ``steal`` time of all CPUs so far [clock ticks] (0 where not reported)."""
    fields = Path("/proc/stat").read_text().splitlines()[0].split()
    return int(fields[8]) if len(fields) > 8 else 0


def floor(args: argparse.Namespace) -> None:
    for schedule in args.schedule:
        prefix = ["chrt", "-f", "80"] if schedule == "fifo" else []
        s0, load = steal_jiffies(), os.getloadavg()[0]
        proc = subprocess.run([*prefix, sys.executable, "-c", FLOOR_LOOP, str(args.seconds)],
                              capture_output=True, text=True, timeout=args.seconds + 60)
        steal_s = (steal_jiffies() - s0) / os.sysconf("SC_CLK_TCK")
        row: dict = {"name": "soak_floor", "schedule": schedule, "seconds": args.seconds,
                     "load_avg_1min": round(load, 2), "steal_s": round(steal_s, 2),
                     "rc": proc.returncode}
        if proc.returncode == 0:
            late_ms = np.array(json.loads(proc.stdout)) * 1e3
            gaps = late_ms + 2.0           # the interval a loop sees when it wakes late
            row |= {"wakeup_late_ms_p50": round(float(np.percentile(late_ms, 50)), 3),
                    "wakeup_late_ms_p99": round(float(np.percentile(late_ms, 99)), 3),
                    "wakeup_late_ms_p999": round(float(np.percentile(late_ms, 99.9)), 3),
                    "wakeup_late_ms_max": round(float(late_ms.max()), 3),
                    "interval_histogram": histogram(gaps)}
        else:
            row["error"] = proc.stderr.strip()[-300:]
        print(json.dumps(row), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="what", required=True)
    p = sub.add_parser("pair", help="controller and emulator processes on udp_multicast")
    p.add_argument("--seconds", type=float, default=600.0)
    p.add_argument("--schedule", nargs="+", choices=("default", "fifo"),
                   default=["default", "fifo"])
    p.add_argument("--neighbour", nargs="+", choices=("off", "on"), default=["off", "on"])
    p.add_argument("--collector", nargs="+", choices=("frozen", "python"), default=["frozen"])
    p.add_argument("--relaxed", action="store_true",
                   help="fault thresholds a loaded machine does not trip (stale sensors, "
                        "overruns, E2E rejections, the drives' watchdog): a memory soak")
    p.add_argument("--workdir", default=None,
                   help="where the traces and logs go (default: the system's temporary "
                        "folder; /dev/shm keeps the disk out of the measurement)")
    d = sub.add_parser("demo", help="hil-bench demo --realtime, repeated")
    d.add_argument("--runs", type=int, default=10)
    d.add_argument("--collector", nargs="+", choices=("frozen", "python"), default=["frozen"])
    d.add_argument("--schedule", nargs="+", choices=("shipped", "default", "fifo"),
                   default=["shipped"],
                   help="shipped: hil_demo.toml's own [runtime] settings (SCHED_FIFO 50, "
                        "mlockall); default: the default scheduler; fifo: SCHED_FIFO 80")
    d.add_argument("--steal", action="store_true",
                   help="set each gap over 8 ms against the hypervisor's steal counter")
    f = sub.add_parser("floor", help="a bare Python loop's wake-up lateness at 500 Hz")
    f.add_argument("--seconds", type=float, default=60.0)
    f.add_argument("--schedule", nargs="+", choices=("default", "fifo"),
                   default=["default", "fifo"])
    args = ap.parse_args()
    {"pair": pair, "demo": demo, "floor": floor}[args.what](args)


if __name__ == "__main__":
    main()
