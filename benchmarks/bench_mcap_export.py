"""Export speed and peak memory of ``hil-bench trace export`` against ``hil-bench trace
decode`` of the same trace (JSON lines on stdout).

The trace: a noise-free lock-step demo run of ``--seed-seconds`` (500 Hz, every frame
of the contract), tiled end to end to ``--minutes`` of bus time and written in the
recorder's candump format (the alive counters repeat at each seam: a few frames per seam
are rejected as counter jumps, as on a bus where frames were lost). Each command runs in
its own process, one after the other, ``--repeat`` times in turns; ``wall_s`` is its
wall time, ``cpu_s`` its user and system CPU time, ``peak_rss_mb`` its own peak resident
memory (``wait4`` in a lean parent process, see :data:`_LAUNCH`), ``x_real_time`` the
trace's bus time over the wall time (``x_real_time_cpu`` over the CPU time: what an
unloaded core would give). The first
line is the SDK's cost of one message on its own (``sdk_log_alone``), the floor under
the exporter's per-frame cost (about 2.2 messages per frame), written as the exporter
writes (zstd chunks compressed on the writing thread). The next is the command line's
start-up (``startup``): ``hil-bench --help`` and ``hil-bench trace export`` of a
ten-frame trace, CPU time and peak memory. ``--minutes-short`` adds the export of a
shorter tiling: the peak memory of both lengths shows what grows with the trace.

Run: ``python benchmarks/bench_mcap_export.py [--minutes 10] [--minutes-short 2]
[--repeat 1] [--base DIR]``; ``--base DIR`` exports the long trace with another checkout
too (e.g. ``git archive`` of an older commit unpacked in DIR), in turns with this one.
The machine is shared: times are noisy.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from can_protocol.recording import open_recorder
from hil_bench.trace.readers import read_trace

_BIN = Path(sys.executable).parent


def seed_trace(path: Path, seconds: float) -> None:
    """A lock-step run of the shipped ball_robot scenario, recorded."""
    from hil_bench.hil.run import run_hil
    from hil_bench.scenario import load_scenario, scenario_path

    with open_recorder(path) as recorder:
        run_hil(load_scenario(scenario_path("ball_robot")), duration_s=seconds, noise=False,
                listener=recorder)


def tile(seed: Path, out: Path, minutes: float) -> tuple[int, float]:
    """``seed`` repeated with shifted stamps up to ``minutes`` of bus time; (frames, span)."""
    tr = read_trace(seed)
    period = float(tr.t[-1] - tr.t[0]) + 0.002
    copies = int(np.ceil(minutes * 60.0 / period))
    ids = [f"{i:03X}" for i in tr.arbitration_id.tolist()]
    data = [tr.payload(i).hex().upper() for i in range(len(tr))]
    t0 = tr.t.tolist()
    frames = 0
    with out.open("w") as f:
        for c in range(copies):
            base = c * period
            f.writelines(f"({base + t:.6f}) vcan0 {i}#{d} R\n"
                         for t, i, d in zip(t0, ids, data, strict=True))
            frames += len(t0)
    return frames, copies * period


#: a lean parent for each measured command: a child's peak RSS (``ru_maxrss``) starts at
#: the RSS of the process it was forked from, which for this script (numpy, the seed
#: run) is larger than the command's own
_LAUNCH = """
import json, os, sys
pid = os.fork()
if pid == 0:
    os.execv(sys.argv[2], sys.argv[2:])
_, status, ru = os.wait4(pid, 0)
with open(sys.argv[1], "w") as f:
    json.dump([os.waitstatus_to_exitcode(status), ru.ru_utime + ru.ru_stime,
               ru.ru_maxrss], f)
"""


def timed(cmd: list[str], pythonpath: str | None = None) -> dict:
    """Wall time, the command's CPU time and its own peak RSS (``pythonpath``: another
    checkout first on the command's ``PYTHONPATH``)."""
    env = None
    if pythonpath is not None:
        env = {**os.environ, "PYTHONPATH": pythonpath}
    with tempfile.NamedTemporaryFile("r", suffix=".json") as result:
        w0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-S", "-c", _LAUNCH, result.name, *cmd],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env,
                              check=False)
        wall = time.perf_counter() - w0
        rc, cpu, maxrss_kb = json.load(result)
    err = proc.stderr.decode()
    return {"wall_s": wall, "cpu_s": cpu, "peak_rss_mb": maxrss_kb / 1024.0, "rc": rc,
            **({"stderr": err[-300:]} if rc else {})}


def sdk_floor(n: int = 200_000) -> dict:
    """The SDK's own cost of one message, alone: ``n`` raw-row-sized JSON payloads logged
    on one channel into an MCAP file (CPU time of this thread per message)."""
    import foxglove
    from foxglove.mcap import MCAPWriteOptions

    with tempfile.TemporaryDirectory() as tmp:
        ctx = foxglove.Context()
        writer = foxglove.open_mcap(Path(tmp) / "floor.mcap", allow_overwrite=True, context=ctx,
                                    writer_options=MCAPWriteOptions(compression_threads=0))
        schema = foxglove.Schema(name="raw", encoding="jsonschema", data=b"{}")
        ch = foxglove.Channel("/raw", schema=schema, message_encoding="json", context=ctx)
        payload = (b'{"t":1700000000.123456,"id":66,"id_hex":"0x042","extended":false,'
                   b'"remote":false,"error":false,"is_fd":false,"dlc":4,"data":"A1B2C3D4",'
                   b'"direction":"rx","channel":"vcan0"}')
        log = ch.base.log
        c0 = time.thread_time()
        for i in range(n):
            log(payload, i)
        cpu = time.thread_time() - c0
        writer.close()
    return {"name": "sdk_log_alone", "messages": n, "cpu_us_per_message": cpu / n * 1e6}


def startup(seed: Path, out: Path) -> list[dict]:
    """The command line's own cost: ``hil-bench --help`` and the export of the first ten
    frames of ``seed``."""
    tiny = out / "tiny.log"
    with seed.open() as f:
        tiny.write_text("".join(f.readline() for _ in range(10)))
    rows = []
    for name, cmd in (("help", [str(_BIN / "hil-bench"), "--help"]),
                      ("export_10_frames", [str(_BIN / "hil-bench"), "trace", "export",
                                            str(tiny), "--mcap", str(out / "tiny.mcap")])):
        rows.append({"name": "startup", "command": name, **timed(cmd)})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--minutes-short", type=float, default=2.0)
    ap.add_argument("--seed-seconds", type=float, default=4.0)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--base", metavar="DIR",
                    help="also export the long trace with the checkout DIR first on "
                         "PYTHONPATH (trace_export_base), in turns with this one")
    args = ap.parse_args()
    print(json.dumps(sdk_floor()), flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        seed_trace(d / "seed.log", args.seed_seconds)
        for row in startup(d / "seed.log", d):
            print(json.dumps(row), flush=True)
        lengths = [("long", args.minutes)] + (
            [("short", args.minutes_short)] if args.minutes_short else [])
        for label, minutes in lengths:
            trace = d / f"{label}.log"
            frames, span = tile(d / "seed.log", trace, minutes)
            export = [str(_BIN / "hil-bench"), "trace", "export", str(trace),
                      "--mcap", str(d / f"{label}.mcap")]
            cases: list[tuple[str, list[str], str | None]] = [("export", export, None)]
            if label == "long":
                cases.insert(0, ("decode", [str(_BIN / "hil-bench"), "trace", "decode",
                                            str(trace), "--out", str(d / f"{label}.csv")],
                                 None))
                if args.base:
                    cases.insert(1, ("export_base", export, args.base))
            for k in range(args.repeat):
                for name, cmd, pythonpath in cases:
                    row = timed(cmd, pythonpath)
                    out = d / (f"{label}.csv" if name == "decode" else f"{label}.mcap")
                    print(json.dumps({
                        "name": f"trace_{name}", "trace": label, "round": k, "frames": frames,
                        "bus_s": span, **row, "x_real_time": span / row["wall_s"],
                        "x_real_time_cpu": span / row["cpu_s"],
                        "us_per_frame": row["wall_s"] / frames * 1e6,
                        "output_mb": out.stat().st_size / 1e6 if out.exists() else None}),
                          flush=True)


if __name__ == "__main__":
    main()
