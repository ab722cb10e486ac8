"""What the hot paths leave to the garbage collector, and what a pass costs.

    python benchmarks/bench_collector.py [--seconds 10]

One JSON line per case:

* ``control_period``: the frames the controller received in a lock-step HIL run of the
  demo, replayed into a fresh core (``benchmarks/bench_runtime.py``), one period =
  handle the period's frames + tick. ``emulator_step``: the emulator's side of a lock-step
  run (its step with the controller's answer). For each, after a warm-up, with automatic
  passes off and the heap frozen (``can_protocol.collector``): per period the net memory
  blocks (``sys.getallocatedblocks``), the net tracked containers (generation-0 count),
  the bytes allocated and freed again within the period (``tracemalloc`` peak above the
  period's start), and after all periods the unreachable objects one full pass finds
  (cyclic garbage) per period.
* ``pass_cost``: the time of a full pass, a young pass after 2000 tracked allocations,
  with the start-up heap as it is and after ``gc.freeze()`` (the controller and emulator
  of the demo built, kernels loaded), with the number of tracked objects.
"""

from __future__ import annotations

import argparse
import gc
import json
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_runtime import controller_frames  # noqa: E402

import can_protocol as cp  # noqa: E402
from firmware_py.runtime.core import ControllerCore  # noqa: E402
from firmware_py.runtime.lockstep import LockstepServer  # noqa: E402
from hil_bench.hil.run import run_hil  # noqa: E402
from hil_bench.hil.setup import scenario_with  # noqa: E402


def _periods(frames, step_id):
    """The frames per period: each list ends with its step frame."""
    out, cur = [], []
    for m in frames:
        cur.append(m)
        if m.arbitration_id == step_id:
            out.append(cur)
            cur = []
    return out


def measure(run_period, n: int, warm: int) -> dict:
    """Run ``run_period(k)`` ``warm`` times, then ``n`` times measured (see the module)."""
    for k in range(warm):
        run_period(k)
    gc.collect()
    gc.freeze()
    gc.disable()
    try:
        blocks0 = sys.getallocatedblocks()
        count0 = gc.get_count()[0]
        # preallocated: a list of ints would itself add a block per period
        transient = np.zeros(n, dtype=np.int64)
        tracemalloc.start()
        for i in range(n):
            base = tracemalloc.get_traced_memory()[0]
            tracemalloc.reset_peak()
            run_period(warm + i)
            transient[i] = tracemalloc.get_traced_memory()[1] - base
        tracemalloc.stop()
        blocks = sys.getallocatedblocks() - blocks0
        tracked = gc.get_count()[0] - count0
        garbage = gc.collect()
    finally:
        gc.enable()
        gc.unfreeze()
    t = transient
    return {"periods": n, "net_blocks_per_period": round(blocks / n, 3),
            "net_tracked_per_period": round(tracked / n, 3),
            "cyclic_garbage_per_period": round(garbage / n, 4),
            "transient_bytes_p50": int(np.percentile(t, 50)),
            "transient_bytes_max": int(t.max())}


def control_period(seconds: float) -> dict:
    frames = controller_frames(seconds)
    core = ControllerCore(scenario_with({}).controller)
    server = LockstepServer(core)
    periods = _periods(frames, cp.frame_id(core.bus, cp.Function.STEP, core.bus.bench))
    warm = len(periods) // 5

    def one(k: int) -> None:
        server.feed_all(periods[k])

    row = measure(one, len(periods) - warm, warm)
    assert core.state == "running", core.fault_reason
    return {"name": "control_period", **row}


def emulator_step(seconds: float) -> dict:
    """The emulator's side of a lock-step run, replayed: each step begins (plant, sensor
    frames, step frame), then takes what the controller answered to it in the run."""
    from hil_bench.emulator.factory import make_emulator
    from hil_bench.emulator.lockstep import LockstepBench
    from hil_bench.hil.setup import initial_state
    scenario = scenario_with({})
    res = run_hil(scenario, duration_s=seconds, keep_frames=True)
    bus = cp.BusConfig()
    from_controller = {cp.Function.TORQUE_CMD, cp.Function.STEP_DONE,
                       cp.Function.CONTROLLER_STATUS, cp.Function.CONTROLLER_TIMING}
    answers: list[list] = []
    for m in res.frames:
        split = cp.split_frame_id(bus, m.arbitration_id)
        if split == (cp.Function.STEP, bus.bench):
            answers.append([])
        elif split is not None and split[0] in from_controller and answers:
            answers[-1].append(m)
    emu = make_emulator(scenario, y0=initial_state(scenario, None), noise=True, seed=1)
    bench = LockstepBench(emu)

    def one(k: int) -> None:
        bench.begin(k)
        for msg in answers[k]:
            emu.handle(msg, bench.t_k)

    row = measure(one, len(answers) - len(answers) // 5, len(answers) // 5)
    return {"name": "emulator_step", **row}


def pass_cost() -> dict:
    scenario = scenario_with({})
    res = run_hil(scenario, duration_s=1.0)          # kernels loaded, both sides built
    keep = [res, ControllerCore(scenario.controller)]

    def timed(generation: int) -> float:
        t0 = time.perf_counter()
        gc.collect(generation)
        return (time.perf_counter() - t0) * 1e6

    def young() -> float:
        junk = [[] for _ in range(2000)]
        us = timed(0)
        del junk
        return us

    row = {"name": "pass_cost", "tracked": len(gc.get_objects())}
    gc.disable()
    try:
        row["full_us"] = round(min(timed(2) for _ in range(3)), 1)
        row["young_us"] = round(float(np.median([young() for _ in range(20)])), 1)
        gc.freeze()
        row["frozen"] = gc.get_freeze_count()
        row["full_frozen_us"] = round(min(timed(2) for _ in range(3)), 1)
        row["young_frozen_us"] = round(float(np.median([young() for _ in range(20)])), 1)
    finally:
        gc.unfreeze()
        gc.enable()
    del keep
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="plant time of the runs")
    args = ap.parse_args()
    for case in (lambda: control_period(args.seconds), lambda: emulator_step(args.seconds),
                 pass_cost):
        print(json.dumps(case()), flush=True)


if __name__ == "__main__":
    main()
