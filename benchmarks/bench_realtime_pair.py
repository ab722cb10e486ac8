"""The real-time pair on the host, with the controller made slow: does it arm and record?

    python benchmarks/bench_realtime_pair.py [--config FILE] [--slow-tick-s 0.03]
                                             [--runs 1] [--plant-s 3.0]

The controller's and the emulator's process shells (``run_controller`` /
``run_emulator``, real time, each recording its side) in two threads on python-can's
virtual bus, as ``tests/e2e/test_realtime_timebase.py`` runs them. ``--slow-tick-s``
adds that much sleep to every controller tick (a slow computer: 0.03 s at 50 Hz makes
every tick overrun; a sleep, so the emulator's thread runs on as a separate process
would). Without ``--config`` the scenario is the one of the SocketCAN real-time case
(``tests/vm/guest_runtime.py::realtime_scenario_text``: ball_robot, 500 Hz plant,
50 Hz loop and streams). One JSON line per run: ticks, overruns, compute p50/p99 [us],
the controller's states in order, its fault, what the emulator last heard, and the
frames each trace holds. Timing figures are noisy on a shared machine.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _scenario_file(out: Path) -> Path:
    sys.path.insert(0, str(ROOT / "tests" / "vm"))
    from guest_runtime import realtime_scenario_text
    path = out / "realtime.toml"
    path.write_text(realtime_scenario_text(ROOT / "hil_bench" / "scenarios" / "ball_robot.toml"))
    return path


def run_once(config: Path, out: Path, slow_s: float, plant_s: float) -> dict:
    """One pair run; returns its figures."""
    from firmware_py.runtime import core as core_mod
    from firmware_py.runtime.bus import make_bus
    from firmware_py.runtime.process import run_controller
    from hil_bench.hil.emulate import run_emulator
    from hil_bench.scenario import load_scenario
    from hil_bench.trace.readers import read_trace

    states: list[str] = []
    faults: list[str] = []
    tick = core_mod.ControllerCore.tick

    def slow_tick(self, now):
        if slow_s:
            time.sleep(slow_s)
        frames = tick(self, now)
        if not states or states[-1] != self.state:
            states.append(self.state)
            if self.state == "fault":
                faults.append(str(self.fault_reason))
        return frames

    scenario = load_scenario(config)
    channel = f"rt-pair-{id(out)}"
    done = threading.Event()
    res: dict = {}

    def emulator() -> None:
        try:
            with make_bus("virtual", channel) as bus:
                res["emu"] = run_emulator(scenario, bus, lockstep=False, record=out / "emu.log",
                                          duration_s=plant_s, startup_timeout_s=60.0)
        finally:
            done.set()

    core_mod.ControllerCore.tick = slow_tick
    try:
        th = threading.Thread(target=emulator, daemon=True)
        with make_bus("virtual", channel) as sniffer:
            th.start()
            if sniffer.recv(timeout=600.0) is None:
                raise RuntimeError("the emulator sent nothing")
        with make_bus("virtual", channel) as bus:
            core = run_controller(scenario.controller, bus, lockstep=False,
                                  record=out / "ctl.log", duration_s=plant_s + 60.0, stop=done)
        th.join(timeout=60)
    finally:
        core_mod.ControllerCore.tick = tick
    emu = res.get("emu")
    loop = core.loop
    return {"name": "realtime_pair", "slow_tick_s": slow_s, "ticks": loop.ticks,
            "overruns": loop.overruns, "compute_p50_us": round(loop.compute_p50_us),
            "compute_p99_us": round(loop.compute_p99_us), "states": states,
            "faults": faults,
            "released": emu is not None and emu.t_release is not None,
            "emulator_heard": None if emu is None or emu.controller_state is None
            else emu.controller_state.name,
            "controller_trace_frames": len(read_trace(out / "ctl.log").t),
            "emulator_trace_frames": len(read_trace(out / "emu.log").t)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, default=None)
    ap.add_argument("--slow-tick-s", type=float, default=0.03)
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument("--plant-s", type=float, default=3.0)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        config = args.config or _scenario_file(Path(tmp))
        for k in range(args.runs):
            out = Path(tmp) / f"run{k}"
            out.mkdir()
            print(json.dumps(run_once(config, out, args.slow_tick_s, args.plant_s)), flush=True)


if __name__ == "__main__":
    main()
