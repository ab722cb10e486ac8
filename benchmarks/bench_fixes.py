"""Position fixes in the shell EKF on the kinematic circle: consistency, outliers, latency.

Truth and IMU samples as ``bench_ekf.py`` (``ekf_circle``: the paper's circle prescribed
as rolling motion, the emulator's IMU model); fixes from the emulator's localizer model
(``hil_bench.emulator.localizer``) of the true contact point; the estimator is
``PositionFixFilter`` over ``ShellEstimator``. One JSON line per study:

* ``fix_nees``: ``--runs`` runs of ``--duration`` s started from an error drawn from the
  filter's initial covariance, fixes 50 Hz / 40 ms / 5 mm: the 17-state NEES at the end of
  each run against the two-sided 95 % band of chi-square(17), the share of runs inside and
  of samples inside (every 0.5 s).
* ``fix_outliers``: 1 % of the fixes off by 0.5 m: how many were rejected, how many good
  fixes were, the largest step of the estimate in one period after the first second.
* ``fix_latency``: the same fixes with 0, 40 and 80 ms of latency, and the 80 ms fixes
  applied as if current (age 0): RMS position error after the first second.
* ``fix_initial_error``: started 0.3 m off: time until the estimate is within 2 cm, the
  largest error after 3 s.
* ``fix_cost``: CPU time of ``update_fix`` (``time.thread_time``, so other processes on
  a loaded machine do not count) per latency, with and without the radius-scale state.

Usage: ``python benchmarks/bench_fixes.py [--runs 50] [--duration 10] [--seed 0]
[--only nees,outliers,latency,initial,cost,long] [--long 600]``. ``fix_long`` (only when
asked): 600 s on a truth that rolls on 0.21 m with the filter at the design 0.20 m, with
fixes and the radius-scale state, and without fixes.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import numpy as np
from ekf_circle import PAPER_BALL, circle_truth, error_state, imu_data, start_quat
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from firmware_py.config.localizer import LocalizerParams
from firmware_py.config.sensors import EncoderSpec, ImuSpec
from firmware_py.estimation import ShellEstimator
from firmware_py.estimation.fix import PositionFixFilter
from hil_bench.emulator.localizer import LocalizerModel, LocalizerSimConfig
from hil_bench.emulator.sensors import quat_matrix

SPEC = ImuSpec()
DT = SPEC.dt


def _wxyz(rot: Rotation) -> np.ndarray:
    q = rot.as_quat()
    return np.concatenate([q[3:4], q[0:3]])


def run(duration: float, seed: int, sim: LocalizerSimConfig | None,
        params: LocalizerParams | None = None, perturb: bool = False,
        pos_err: tuple[float, float] = (0.0, 0.0), as_if_now: bool = False,
        check_every: int = 250, R_true: float = PAPER_BALL.R) -> dict:
    """One run; returns the position errors, the NEES samples and the filter. ``R_true``:
    the radius the truth rolls on (the filter keeps the design radius, scale 1)."""
    t = np.arange(0.0, duration, DT)
    truth = circle_truth(t, R_true, start_quat())
    data = imu_data(truth, SPEC, dataclasses.replace(PAPER_BALL, R=R_true), seed)
    filt = PositionFixFilter(ShellEstimator(SPEC, EncoderSpec(), PAPER_BALL, dt=DT),
                             params or LocalizerParams())
    rng = np.random.default_rng(10_000 + seed)
    d0 = rng.multivariate_normal(np.zeros(17), filt.ekf.P) if perturb else np.zeros(17)
    q0 = _wxyz(Rotation.from_rotvec(-d0[0:3]) * Rotation.from_quat(
        np.r_[truth.quat[0][1:4], truth.quat[0][0]]))
    mount = quat_matrix(np.asarray(SPEC.mount_quat, float))
    filt.reset(q0, truth.pos[0] - d0[15:17] + np.asarray(pos_err),
               quat_matrix(q0) @ mount @ data.gyro[0])
    loc = LocalizerModel(sim) if sim is not None else None
    err = np.empty(len(t))
    est = np.empty((len(t), 2))
    nees, outcomes, cost = [], [], []
    for k in range(len(t)):
        if k:
            filt.predict(DT)
        filt.update_imu(data.gyro[k], data.accel[k], float(t[k]))
        if loc is not None:
            for f in loc.step(float(t[k]), truth.pos[k]):
                c0 = time.thread_time()
                st = filt.update_fix(f.x, f.y, f.std, 0.0 if as_if_now else f.age)
                cost.append(time.thread_time() - c0)
                outcomes.append((st, f.outlier))
        n = filt.ekf.nominal
        est[k] = n[16:18]
        err[k] = float(np.hypot(*(n[16:18] - truth.pos[k])))
        if (k + 1) % check_every == 0:
            e = error_state(n, truth, k, data, mount)
            nees.append(float(e @ np.linalg.solve(filt.ekf.P, e)))
    return {"t": t, "err": err, "est": est, "nees": np.array(nees), "outcomes": outcomes,
            "filt": filt, "cost": np.array(cost)}


def nees_study(runs: int, duration: float, seed: int) -> dict:
    sim = LocalizerSimConfig(rate_hz=50.0, latency_s=0.04, noise_std_m=0.005)
    lo, hi = chi2.ppf([0.025, 0.975], 17)
    final, inside, rms = [], [], []
    for r in range(runs):
        out = run(duration, seed + r, dataclasses.replace(sim, seed=seed + r), perturb=True)
        final.append(out["nees"][-1])
        inside.append(float(np.mean((out["nees"] > lo) & (out["nees"] < hi))))
        rms.append(float(np.sqrt(np.mean(out["err"][out["t"] > 1.0] ** 2))))
    f = np.array(final)
    return {"name": "fix_nees", "runs": runs, "duration_s": duration, "dof": 17,
            "localizer": "50 Hz, 40 ms, 5 mm", "band95": [round(lo, 2), round(hi, 2)],
            "runs_inside": int(np.sum((f > lo) & (f < hi))),
            "fraction_runs_inside": round(float(np.mean((f > lo) & (f < hi))), 3),
            "fraction_samples_inside": round(float(np.mean(inside)), 3),
            "final_nees_mean": round(float(f.mean()), 2),
            "position_rms_m_median": float(np.median(rms))}


def outlier_study(duration: float, seed: int) -> dict:
    sim = LocalizerSimConfig(rate_hz=50.0, latency_s=0.04, noise_std_m=0.005,
                             outlier_fraction=0.01, outlier_m=0.5, seed=seed)
    out = run(duration, seed, sim)
    oc = out["outcomes"]
    steps = np.linalg.norm(np.diff(out["est"], axis=0), axis=1)[out["t"][1:] > 1.0]
    st = out["filt"].fix_status()
    return {"name": "fix_outliers", "duration_s": duration, "fixes": len(oc),
            "outliers": int(sum(bool(o) for _, o in oc)),
            "outliers_rejected": int(sum(bool(o) and s == "rejected_gate" for s, o in oc)),
            "good_rejected": int(sum((not o) and s == "rejected_gate" for s, o in oc)),
            "rejected_counted": st.rejected_gate, "reacquired": st.reacquired,
            "max_step_per_period_m": float(steps.max()),
            "motion_per_period_m": PAPER_BALL.R * DT,
            "position_rms_m": float(np.sqrt(np.mean(out["err"][out["t"] > 1.0] ** 2)))}


def latency_study(duration: float, seed: int) -> dict:
    res = {}
    for label, lat, now in (("0ms", 0.0, False), ("40ms", 0.04, False), ("80ms", 0.08, False),
                            ("80ms_as_if_now", 0.08, True)):
        sim = LocalizerSimConfig(rate_hz=50.0, latency_s=lat, noise_std_m=0.005, seed=seed)
        out = run(duration, seed, sim, as_if_now=now)
        res[label] = float(np.sqrt(np.mean(out["err"][out["t"] > 1.0] ** 2)))
    return {"name": "fix_latency", "duration_s": duration, "position_rms_m": res,
            "ratio_80_over_0": round(res["80ms"] / res["0ms"], 3),
            "ratio_as_if_now_over_80": round(res["80ms_as_if_now"] / res["80ms"], 2)}


def initial_study(duration: float, seed: int) -> dict:
    sim = LocalizerSimConfig(rate_hz=50.0, latency_s=0.04, noise_std_m=0.005, seed=seed)
    out = run(duration, seed, sim, pos_err=(0.3, 0.0))
    t, err = out["t"], out["err"]
    above = np.nonzero(err > 0.02)[0]
    return {"name": "fix_initial_error", "initial_error_m": float(err[0]),
            "time_to_2cm_s": float(t[above[-1] + 1]) if above.size else 0.0,
            "max_error_after_3s_m": float(err[t >= 3.0].max()),
            "reacquired": out["filt"].fix_status().reacquired}


def long_study(duration: float, seed: int) -> list[dict]:
    """The truth rolls on 0.21 m, the filter's design radius is 0.20 m (scale 1): with
    fixes (radius-scale state on) and without, the position error over ``duration``."""
    rows = []
    sim = LocalizerSimConfig(rate_hz=50.0, latency_s=0.04, noise_std_m=0.005, seed=seed)
    for label, cfg in (("fixes 50 Hz, 40 ms, 5 mm", sim), ("no fixes", None)):
        out = run(duration, seed, cfg, params=LocalizerParams(radius_state=True), R_true=0.21,
                  check_every=10**9)
        t, err = out["t"], out["err"]
        st = out["filt"].fix_status()
        rows.append({"name": "fix_long", "run": label, "duration_s": duration,
                     "R_true_m": 0.21, "R_design_m": PAPER_BALL.R,
                     "position_rms_m": float(np.sqrt(np.mean(err**2))),
                     "position_rms_tail_m": float(np.sqrt(np.mean(err[t >= 0.75 * t[-1]] ** 2))),
                     "position_max_after_3s_m": float(err[t >= 3.0].max()),
                     "position_error_at_60s_600s_m": [float(err[min(int(x / DT), len(t) - 1)])
                                                       for x in (60.0, duration)],
                     "radius_scale": st.radius_scale, "radius_scale_std": st.radius_scale_std,
                     "accepted": st.accepted, "rejected_gate": st.rejected_gate})
    return rows


def cost_study(duration: float, seed: int) -> list[dict]:
    rows = []
    for radius in (False, True):
        for lat in (0.0, 0.04, 0.08):
            sim = LocalizerSimConfig(rate_hz=50.0, latency_s=lat, seed=seed)
            out = run(duration, seed, sim, params=LocalizerParams(radius_state=radius))
            c = out["cost"] * 1e6
            rows.append({"name": "fix_cost", "radius_state": radius, "latency_s": lat,
                         "update_fix_cpu_us_p50": round(float(np.median(c)), 1),
                         "update_fix_cpu_us_p99": round(float(np.percentile(c, 99)), 1)})
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=50)
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--only", default="nees,outliers,latency,initial,cost")
    parser.add_argument("--long", type=float, default=600.0,
                        help="duration of the 'long' study (in --only) [s]")
    args = parser.parse_args(argv)
    only = set(args.only.split(","))
    if "initial" in only:
        print(json.dumps(initial_study(6.0, args.seed + 1)), flush=True)
    if "outliers" in only:
        print(json.dumps(outlier_study(60.0, args.seed + 2)), flush=True)
    if "latency" in only:
        print(json.dumps(latency_study(30.0, args.seed + 3)), flush=True)
    if "cost" in only:
        for row in cost_study(5.0, args.seed + 4):
            print(json.dumps(row), flush=True)
    if "long" in only:
        for row in long_study(args.long, args.seed + 5):
            print(json.dumps(row), flush=True)
    if "nees" in only:
        print(json.dumps(nees_study(args.runs, args.duration, args.seed + 100)), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
