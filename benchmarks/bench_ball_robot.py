"""Speed of the ball robot law: one law step and the offline closed loop.

Usage: ``python benchmarks/bench_ball_robot.py [--n 20000]``. Prints one JSON object per
line: ``ball_robot_step`` (the law's ``step`` as the runtime calls it, Python wrapper
included), ``ball_robot_kernel`` (the numba kernel alone) with p50/p99 in microseconds, and
``ball_robot_sim`` with the ratio of simulated to wall-clock time (500 Hz law, 2 kHz plant).
Timings on a shared machine are noisy; run twice and compare.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from firmware_py.control.ball_robot_kernels import BALL_ROBOT_DIAG, ball_robot_kernel
from hil_bench.scenario import load_scenario, scenario_path
from hil_bench.sim import build_law, simulate_scenario


def _percentiles(samples_ns: list[int]) -> tuple[float, float]:
    a = np.asarray(samples_ns, dtype=float) / 1e3
    return float(np.percentile(a, 50)), float(np.percentile(a, 99))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=20000, help="timed law steps")
    args = ap.parse_args(argv)
    sc = load_scenario(scenario_path("ball_robot"))
    law = build_law(sc)
    rng = np.random.default_rng(1)
    z = law.reset()
    meas = np.zeros(12)
    warm = 500
    step_ns: list[int] = []
    for k in range(args.n + warm):
        t = k * law.dt
        meas[0:5] = law.reference.at(t)[0:5]
        meas[0:2] += rng.normal(scale=0.02, size=2)
        meas[8:10] = rng.normal(scale=0.1, size=2)
        t0 = time.perf_counter_ns()
        _, z, _ = law.step(t, meas, z)
        if k >= warm:
            step_ns.append(time.perf_counter_ns() - t0)
    p50, p99 = _percentiles(step_ns)
    print(json.dumps({"name": "ball_robot_step", "p50_us": round(p50, 2), "p99_us": round(p99, 2)}))

    ref = law.reference.at(1.0)
    tau, zo, diag = np.empty(2), np.empty(law.n_state), np.empty(len(BALL_ROBOT_DIAG))
    kern_ns: list[int] = []
    for k in range(args.n + warm):
        t0 = time.perf_counter_ns()
        ball_robot_kernel(1.0, meas, ref, z, law.pv, law.gv, law.bkind, law.border, law.nb_fixed,
                          law.bparam, True, law.dt, law.fe, law.fp, law.fsig, tau, zo, diag)
        if k >= warm:
            kern_ns.append(time.perf_counter_ns() - t0)
    p50, p99 = _percentiles(kern_ns)
    print(json.dumps({"name": "ball_robot_kernel", "p50_us": round(p50, 2),
                      "p99_us": round(p99, 2)}))

    simulate_scenario(sc, duration_s=1.0)            # compile and warm
    res = simulate_scenario(sc, duration_s=60.0)
    print(json.dumps({"name": "ball_robot_sim", "realtime_factor": round(60.0 / res.wall_s, 1),
                      "control_hz": sc.sim.control_hz, "plant_hz": sc.sim.plant_hz}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
