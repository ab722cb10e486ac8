"""The cost of a delayed position fix: the compiled re-filtering against the Python loop,
side by side in one run. One JSON line per measurement.

* ``fix_replay_cost``: the kinematic circle of ``bench_fixes.py`` (emulator IMU and
  localizer models, fixes 50 Hz / 5 mm), two ``PositionFixFilter`` fed the same inputs,
  one with ``replay="python"`` (the loop over the filter's kernels) and one with
  ``replay="compiled"`` (``fix_replay.replay_kernel``); each ``update_fix`` is timed on
  the wall clock (``perf_counter``) and in thread CPU time (``thread_time``: another
  process on a loaded machine does not count), the two calls one right after the other.
  Per latency (40, 80 ms), with and without the radius-scale state: p50 / p99 per fix
  and the ratio python / compiled. The two filters' positions are checked equal.
* ``control_cycle_fixes``: the frames the controller received in a lock-step HIL run of
  ``hil_localizer`` (the demo with a 50 Hz / 40 ms localizer on the bus, radius state),
  replayed into two fresh controller cores, one per replay mode, period by period
  alternately: wall time of handle(frames) + tick per period, p50 / p99 / max, all
  periods and those with a fix, after the first tenth (start-up).

Usage: ``python benchmarks/bench_fix_replay.py [--duration 10] [--hil 6] [--seed 0]
[--only cost,cycle]``. Numbers depend on the machine's load; the ratios, measured side by
side, are what to quote.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from bench_runtime import controller_frames
from ekf_circle import PAPER_BALL, circle_truth, imu_data, start_quat

import can_protocol as cp
from firmware_py.config.localizer import LocalizerParams
from firmware_py.config.sensors import EncoderSpec, ImuSpec
from firmware_py.estimation import ShellEstimator
from firmware_py.estimation.fix import PositionFixFilter
from firmware_py.runtime.core import ControllerCore
from firmware_py.runtime.lockstep import LockstepServer
from hil_bench.emulator.localizer import LocalizerModel, LocalizerSimConfig
from hil_bench.emulator.sensors import quat_matrix
from hil_bench.hil.setup import scenario_with

SPEC = ImuSpec()
DT = SPEC.dt
MODES = ("python", "compiled")
LOCALIZER_TOML = Path(__file__).resolve().parents[1] / "hil_bench" / "scenarios" / \
    "hil_localizer.toml"


def _pct(x: np.ndarray, q: float) -> float:
    return round(float(np.percentile(x, q)), 1)


def replay_cost(duration: float, seed: int, latency: float, radius: bool) -> dict:
    """Both replay modes on one circle run; per-fix wall and CPU time [us]."""
    t = np.arange(0.0, duration, DT)
    truth = circle_truth(t, PAPER_BALL.R, start_quat())
    data = imu_data(truth, SPEC, PAPER_BALL, seed)
    params = LocalizerParams(radius_state=radius)
    filters = {m: PositionFixFilter(ShellEstimator(SPEC, EncoderSpec(), PAPER_BALL, dt=DT),
                                    params, replay=m) for m in MODES}
    mount = quat_matrix(np.asarray(SPEC.mount_quat, float))
    q0 = truth.quat[0]
    for f in filters.values():
        f.reset(q0, truth.pos[0], quat_matrix(q0) @ mount @ data.gyro[0])
        f.exercise_kernels()            # compiled / loaded outside the timing
        f.reset(q0, truth.pos[0], quat_matrix(q0) @ mount @ data.gyro[0])
    loc = LocalizerModel(LocalizerSimConfig(rate_hz=50.0, latency_s=latency,
                                            noise_std_m=0.005, seed=seed))
    wall = {m: [] for m in MODES}
    cpu = {m: [] for m in MODES}
    max_diff = 0.0
    for k in range(len(t)):
        for f in filters.values():
            if k:
                f.predict(DT)
            f.update_imu(data.gyro[k], data.accel[k], float(t[k]))
        for fx in loc.step(float(t[k]), truth.pos[k]):
            order = MODES if k % 2 else MODES[::-1]     # neither always goes first
            for m in order:
                c0, w0 = time.thread_time(), time.perf_counter()
                filters[m].update_fix(fx.x, fx.y, fx.std, fx.age)
                wall[m].append(time.perf_counter() - w0)
                cpu[m].append(time.thread_time() - c0)
        max_diff = max(max_diff, float(np.max(np.abs(filters["python"].ekf.nominal[16:18]
                                                     - filters["compiled"].ekf.nominal[16:18]))))
    row: dict = {"name": "fix_replay_cost", "latency_s": latency, "radius_state": radius,
                 "fixes": len(wall["python"]), "periods_replayed_per_fix": round(latency / DT)}
    for m in MODES:
        w, c = np.array(wall[m]) * 1e6, np.array(cpu[m]) * 1e6
        row[m] = {"wall_us_p50": _pct(w, 50), "wall_us_p99": _pct(w, 99),
                  "cpu_us_p50": _pct(c, 50), "cpu_us_p99": _pct(c, 99)}
    p, c = row["python"], row["compiled"]
    row["ratio_python_over_compiled"] = {
        k: round(p[k] / max(c[k], 1e-9), 1) for k in ("wall_us_p50", "wall_us_p99",
                                                     "cpu_us_p50", "cpu_us_p99")}
    row["max_position_difference_m"] = max_diff
    return row


def localizer_frames(seconds: float) -> list:
    """The frames the controller received in a lock-step HIL run of ``hil_localizer``."""
    scenario = scenario_with({}, LOCALIZER_TOML.read_text())
    return scenario, controller_frames(seconds, scenario,
                                       frozenset({cp.Function.POSITION_FIX}))


def control_cycle(seconds: float) -> list[dict]:
    scenario, frames = localizer_frames(seconds)
    servers, cores = {}, {}
    for m in MODES:
        core = ControllerCore(scenario.controller)
        core.estimator.replay = m
        cores[m], servers[m] = core, LockstepServer(core)
    step_id = cp.frame_id(cores["python"].bus, cp.Function.STEP, cores["python"].bus.bench)
    fix_fn = cp.Function.POSITION_FIX
    steps: list[list] = [[]]
    fix_in_step: list[bool] = [False]
    for msg in frames:
        steps[-1].append(msg)
        split = cp.split_frame_id(cores["python"].bus, msg.arbitration_id)
        fix_in_step[-1] |= split is not None and split[0] == fix_fn
        if msg.arbitration_id == step_id:
            steps.append([])
            fix_in_step.append(False)
    samples = {m: [] for m in MODES}
    for k, batch in enumerate(steps):
        order = MODES if k % 2 else MODES[::-1]
        for m in order:
            t0 = time.perf_counter()
            for msg in batch:
                servers[m].feed(msg)
            samples[m].append((time.perf_counter() - t0) * 1e6)
    rows = []
    skip = len(steps) // 10
    has_fix = np.array(fix_in_step)[skip:]
    for m in MODES:
        assert cores[m].state == "running", cores[m].fault_reason
        s = np.array(samples[m])[skip:]
        st = cores[m].estimator.fix_status()
        rows.append({"name": "control_cycle_fixes", "replay": m, "scenario": "hil_localizer",
                     "seconds": seconds, "periods": int(s.size),
                     "periods_with_fix": int(has_fix.sum()),
                     "p50_us": _pct(s, 50), "p99_us": _pct(s, 99), "max_us": _pct(s, 100),
                     "with_fix_p50_us": _pct(s[has_fix], 50),
                     "with_fix_p99_us": _pct(s[has_fix], 99),
                     "without_fix_p99_us": _pct(s[~has_fix], 99),
                     "fixes_accepted": st.accepted, "radius_scale": round(st.radius_scale, 5)})
    p, c = rows
    rows.append({"name": "control_cycle_fixes_ratio",
                 **{k: round(p[k] / c[k], 2) for k in ("p50_us", "p99_us", "with_fix_p50_us",
                                                        "with_fix_p99_us")}})
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0,
                        help="circle run per cost row [s]")
    parser.add_argument("--hil", type=float, default=6.0, help="HIL run replayed [s]")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--only", default="cost,cycle")
    args = parser.parse_args(argv)
    only = set(args.only.split(","))
    if "cost" in only:
        for radius in (False, True):
            for lat in (0.04, 0.08):
                print(json.dumps(replay_cost(args.duration, args.seed, lat, radius)),
                      flush=True)
    if "cycle" in only:
        for row in control_cycle(args.hil):
            print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
