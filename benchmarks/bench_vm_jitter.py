"""Fixed-rate loop jitter over real SocketCAN, in the QEMU guest (or natively with vcan).

    python benchmarks/bench_vm_jitter.py [--backend auto|native|qemu] [--seconds 3]
                                         [--rates 100,200,500,1000] [--controller]

The host side boots one kernel with vcan0 (``hil_bench.vmcan``) and runs this file
there with ``--inner``.  Inside, for each rate, the controller's real-time shell
(``firmware_py.runtime.loop.run_realtime``: absolute deadlines, receive while
waiting) drives a small core that sends a 4-byte torque-sized frame per period while
the kernel's broadcast manager feeds it a sensor frame per period, as a sensor node
would.  Prints one JSON line per rate,
``{"name", "p50_us", "p99_us", "max_us", "overruns", "ticks", "rate_hz", "backend"}``
(|actual period - T| percentiles, after a 1 s warm-up), then the highest sustained
rate: no more than 1 % overruns and p99 jitter under a quarter of the period.  The
guest runs under TCG on a shared machine: the figures are noisy.

``--controller`` runs the real controller process in real time against the emulator
process instead and takes the jitter from the controller's own loop log (its window of
the last 2000 periods); run ``python -m pytest tests/vm`` once first so the numba cache
exists, or each process compiles for many minutes under TCG.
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
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


class _TorqueLoopCore:
    """Stand-in core: counts sensor frames, returns one torque-sized frame per tick."""

    def __init__(self) -> None:
        import can

        self._can = can
        self.received = 0
        self.state = "running"
        self.k = 0

    def handle(self, msg, now: float) -> None:
        self.received += 1

    def tick(self, now: float) -> list:
        self.k += 1
        return [self._can.Message(arbitration_id=0x042, data=self.k.to_bytes(4, "little"),
                                  is_extended_id=False)]

    def report_bus_error(self, kind: str, now: float) -> None:
        self.state = f"fault:{kind}"

    def report_overrun(self, overran: bool) -> None:
        pass

    def report_pause(self, length_s: float, now: float) -> None:
        pass

    def report_loop(self, stats) -> None:
        pass


def _inner(rates: list[float], seconds: float, backend: str,
           warmup_s: float = 1.0) -> list[dict]:
    import can

    from firmware_py.runtime.loop import run_realtime

    out = []
    for rate in rates:
        period = 1.0 / rate
        feeder = can.Bus(interface="socketcan", channel="vcan0", ignore_config=True)
        task = feeder.send_periodic(
            can.Message(arbitration_id=0x104, data=bytes(8), is_extended_id=False), period)
        bus = can.Bus(interface="socketcan", channel="vcan0", ignore_config=True,
                      can_filters=[{"can_id": 0x104, "can_mask": 0x7FF, "extended": False}])
        # Warm-up first: under TCG the first pass through new code is translated, which
        # costs hundreds of ms once and says nothing about the steady loop.
        run_realtime(_TorqueLoopCore(), bus, period, duration_s=warmup_s)
        core = _TorqueLoopCore()
        stats = run_realtime(core, bus, period, duration_s=seconds,
                             window=int(rate * seconds) + 10)
        task.stop()
        bus.shutdown()
        feeder.shutdown()
        row = {
            "name": f"socketcan_loop_{int(rate)}hz_{backend}",
            "p50_us": round(stats.jitter_p50_us, 1),
            "p99_us": round(stats.jitter_p99_us, 1),
            "max_us": round(stats.jitter_max_us, 1),
            "compute_p50_us": round(stats.compute_p50_us, 1),
            "overruns": stats.overruns,
            "ticks": stats.ticks,
            "sensor_frames": core.received,
            "rate_hz": rate,
            "backend": backend,
        }
        print(json.dumps(row), flush=True)
        out.append(row)
    return out


# the loop's log line (firmware_py.runtime.loop); fields between these may come and go
_JITTER_LOG = re.compile(r"loop: jitter p50/p99/max (\d+)/(\d+)/(\d+) us, compute "
                         r"p50/p99/max (\d+)/(\d+)/(\d+) us, [^\n]*?overruns (\d+), "
                         r"[^\n]*?state (\w+)")


def _controller_inner(rates: list[float], seconds: float, backend: str) -> list[dict]:
    """The real controller process (``firmware-py run --realtime``) against the emulator
    process (``hil-bench emulate --realtime``) on vcan0; jitter from the controller's log."""
    out_dir = Path(os.environ.get("VMCAN_OUT", "/tmp"))
    scenario = ROOT / "hil_bench" / "scenarios" / "ball_robot.toml"
    rows = []
    for rate in rates:
        config = out_dir / f"bench_{int(rate)}hz.toml"
        text = scenario.read_text()
        if "[runtime]" in text:
            raise SystemExit(f"{scenario} has a [runtime] table; cannot set rate_hz")
        config.write_text(text + f"\n[runtime]\nrate_hz = {rate}\ntiming = \"realtime\"\n")
        common = ["--config", str(config), "--interface", "socketcan", "--channel", "vcan0",
                  "--realtime"]
        # The emulator first, and the controller once its sensor frames flow, so the
        # measured window has the controller armed and running its law.
        emu = subprocess.Popen(["hil-bench", "emulate", *common, "--duration", "1e6"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        import can

        with can.Bus(interface="socketcan", channel="vcan0", ignore_config=True,
                     can_filters=[{"can_id": 0x104, "can_mask": 0x7FF,
                                   "extended": False}]) as watch:
            if watch.recv(timeout=900) is None:
                raise SystemExit("the emulator sent no sensor frame")
        ctl = subprocess.Popen(["firmware-py", "-v", "run", *common, "--duration", str(seconds)],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        log_text, _ = ctl.communicate(timeout=900)
        emu.terminate()
        emu.wait(timeout=60)
        found = _JITTER_LOG.findall(log_text)
        if not found:
            print(log_text[-2000:], file=sys.stderr)
            continue
        p50, p99, mx, c50, c99, _cmax, overruns, state = found[-1]
        row = {"name": f"controller_loop_{int(rate)}hz_{backend}", "p50_us": float(p50),
               "p99_us": float(p99), "max_us": float(mx), "compute_p50_us": float(c50),
               "compute_p99_us": float(c99), "overruns": int(overruns),
               "ticks": int(rate * min(seconds, 5.0 * len(found))), "state": state,
               "rate_hz": rate, "backend": backend}
        print(json.dumps(row), flush=True)
        rows.append(row)
    return rows


def sustained(row: dict) -> bool:
    """At most 1 % overruns and p99 period error below a quarter of the period."""
    period_us = 1e6 / row["rate_hz"]
    return row["overruns"] <= 0.01 * max(row["ticks"], 1) and row["p99_us"] < 0.25 * period_us


def _guest_caches(run_dir: Path) -> dict[str, str]:
    """numba and matplotlib caches the guest can load (see tests/vm/conftest.py): compiled
    on the host for a generic CPU, copied into the run directory (the guest's only
    writable share; numba ignores a cache it cannot write)."""
    from hil_bench.vmcan import cache_dir

    for name in ("numba", "mpl"):
        if (cache_dir() / name).exists():
            shutil.copytree(cache_dir() / name, run_dir / name)
    return {"NUMBA_CACHE_DIR": str(run_dir / "numba"), "NUMBA_CPU_NAME": "generic",
            "MPLCONFIGDIR": str(run_dir / "mpl")}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--backend", default=None, choices=("auto", "native", "qemu"))
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--rates", default="100,200,500,1000")
    parser.add_argument("--controller", action="store_true",
                        help="the real controller and emulator processes (slow to start "
                             "under TCG: minutes per rate)")
    parser.add_argument("--inner", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    rates = [float(r) for r in args.rates.split(",")]
    if args.inner:
        if args.controller:
            _controller_inner(rates, args.seconds, args.inner)
        else:
            _inner(rates, args.seconds, args.inner)
        return 0

    sys.path.insert(0, str(ROOT))
    from hil_bench.vmcan import choose_backend, run_with_vcan

    backend = choose_backend(args.backend)
    start = time.monotonic()
    run_dir = Path(tempfile.mkdtemp(prefix="vmcan-bench-"))
    run = run_with_vcan(
        [sys.executable, str(Path(__file__).resolve()), "--inner", backend,
         "--seconds", str(args.seconds), "--rates", args.rates,
         *(["--controller"] if args.controller else [])],
        backend=backend, cwd=str(ROOT), env=_guest_caches(run_dir), run_dir=run_dir,
        timeout_s=1800,
    )
    rows = []
    for line in run.output.splitlines():
        if line.startswith("{"):
            rows.append(json.loads(line))
            print(line)
    shutil.rmtree(run_dir, ignore_errors=True)
    if run.returncode != 0 or not rows:
        print(run.output, file=sys.stderr)
        return 1
    ok = [r["rate_hz"] for r in rows if sustained(r)]
    print(json.dumps({
        "name": f"{'controller' if args.controller else 'socketcan'}_loop_max_sustained_"
                f"{backend}",
        "rate_hz": max(ok) if ok else None,
        "boot_s": None if run.boot_s is None else round(run.boot_s, 1),
        "wall_s": round(time.monotonic() - start, 1),
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main())
