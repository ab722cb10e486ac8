"""Benchmark of the shell EKF: consistency (NEES), accuracy against ahrs, speed.

Data: the ball's circle reference as a prescribed kinematic motion (see
``ekf_circle.py``; rolling without slip, closed-form truth) sampled by the emulator's
IMU model (``hil_bench.emulator.sensors.ImuModel``) with the default ``ImuSpec``.

Prints JSON lines:

* ``ekf_nees`` (once per ``--nees-jerk-psd`` value: the default 100 and the 4 that
  suits the smooth circle): per Monte-Carlo run the 17-state NEES at the end of the run, and the
  fraction of runs inside the two-sided 95 % chi-square band (17 dof); also the
  fraction of all (run, checkpoint) samples inside the band and the mean NEES per
  degree of freedom of each block.
* ``ekf_vs_ahrs``: tilt, heading and world-omega RMSE (t > 1 s) of this EKF and of
  ahrs' Madgwick, Mahony and EKF (a few gains each) on the same IMU samples, all
  started from the true initial orientation, no magnetometer.
* ``ekf_predict_update``, ``ekf_predict``, ``ekf_update_imu``: ``p50_us``/``p99_us`` per
  control period on this machine (noisy on a shared machine).
* ``ekf_closed_loop`` (three times): the ``ball_robot`` law fed by the EKF versus by the
  true state in the offline simulator (``ekf_closed_loop.py``), the estimator
  dead-reckoning with the design radius, with the radius of a calibration roll and with
  the plant's.

Usage: ``python benchmarks/bench_ekf.py [--runs 50] [--duration 10] [--out FILE]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np
from scipy.stats import chi2

sys.path.insert(0, str(Path(__file__).parent))

from ahrs.filters import EKF as AhrsEKF  # noqa: E402
from ahrs.filters import Madgwick, Mahony  # noqa: E402
from ekf_circle import (  # noqa: E402
    PAPER_BALL,
    _rot,
    circle_truth,
    imu_data,
    run_ekf,
    start_quat,
    tilt_heading_errors,
)
from ekf_closed_loop import run as closed_loop_run  # noqa: E402

from firmware_py.config.sensors import EncoderSpec, EstimatorParams, ImuSpec  # noqa: E402
from firmware_py.estimation import ShellEstimator  # noqa: E402

BLOCKS = {"theta": (0, 3), "omega": (3, 6), "alpha": (6, 9), "gyro_bias": (9, 12),
          "accel_bias": (12, 15), "position": (15, 17)}


def nees_study(runs: int, duration: float, seed: int, spec: ImuSpec,
               est: EstimatorParams) -> dict:
    dt = 1.0 / spec.rate_hz
    t = np.arange(0.0, duration, dt)
    truth = circle_truth(t, PAPER_BALL.R, start_quat())
    lo, hi = chi2.ppf([0.025, 0.975], 17)
    final, inside, per_block = [], [], {k: [] for k in BLOCKS}
    for r in range(runs):
        data = imu_data(truth, spec, PAPER_BALL, seed + r)
        run = run_ekf(truth, data, spec, PAPER_BALL, est,
                      np.random.default_rng(10_000 + seed + r), check_every=int(0.5 / dt))
        nees = np.array([e @ np.linalg.solve(P, e) for e, P in zip(run.err, run.cov,
                                                                   strict=True)])
        final.append(float(nees[-1]))
        inside.append(float(np.mean((nees > lo) & (nees < hi))))
        for name, (a, b) in BLOCKS.items():
            per_block[name].append(np.mean([
                e[a:b] @ np.linalg.solve(P[a:b, a:b], e[a:b]) / (b - a)
                for e, P in zip(run.err, run.cov, strict=True)]))
    final_a = np.array(final)
    return {
        "name": "ekf_nees", "runs": runs, "duration_s": duration, "dof": 17,
        "band95": [round(float(lo), 2), round(float(hi), 2)],
        "final_nees_mean": round(float(final_a.mean()), 2),
        "fraction_runs_inside": round(float(np.mean((final_a > lo) & (final_a < hi))), 3),
        "fraction_samples_inside": round(float(np.mean(inside)), 3),
        "nees_per_dof_by_block": {k: round(float(np.mean(v)), 2) for k, v in per_block.items()},
        "angular_jerk_psd": est.angular_jerk_psd,
        "truth": "prescribed kinematic circle, omega_r = (cos(pi t/10), -sin(pi t/10), 0)",
    }


def _rmse(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x**2)))


def _scores(q_est: np.ndarray, omega_est: np.ndarray, truth, mask: np.ndarray) -> dict:
    tilt, head = tilt_heading_errors(q_est, truth.quat)
    w_err = np.linalg.norm(omega_est - truth.omega, axis=1)
    return {"tilt_rmse_rad": _rmse(tilt[mask]), "heading_rmse_rad": _rmse(head[mask]),
            "omega_rmse_rad_s": _rmse(w_err[mask])}


def anchors_study(runs: int, duration: float, seed: int, spec: ImuSpec,
                  est: EstimatorParams) -> dict:
    dt = 1.0 / spec.rate_hz
    t = np.arange(0.0, duration, dt)
    truth = circle_truth(t, PAPER_BALL.R, start_quat())
    mask = t > 1.0
    q0 = truth.quat[0]
    acc_var_norm = (spec.accel_sample_std / PAPER_BALL.g) ** 2
    filters = {
        "madgwick_gain0.01": lambda d: Madgwick(gyr=d.gyro, acc=d.accel, frequency=spec.rate_hz,
                                                q0=q0, gain=0.01).Q,
        "madgwick_gain0.033": lambda d: Madgwick(gyr=d.gyro, acc=d.accel,
                                                 frequency=spec.rate_hz, q0=q0, gain=0.033).Q,
        "madgwick_gain0.1": lambda d: Madgwick(gyr=d.gyro, acc=d.accel, frequency=spec.rate_hz,
                                               q0=q0, gain=0.1).Q,
        "mahony_default": lambda d: Mahony(gyr=d.gyro, acc=d.accel, frequency=spec.rate_hz,
                                           q0=q0).Q,
        "mahony_kp0.3": lambda d: Mahony(gyr=d.gyro, acc=d.accel, frequency=spec.rate_hz,
                                         q0=q0, k_P=0.3, k_I=0.05).Q,
        "ahrs_ekf_default": lambda d: AhrsEKF(gyr=d.gyro, acc=d.accel, frequency=spec.rate_hz,
                                              q0=q0).Q,
        "ahrs_ekf_datasheet": lambda d: AhrsEKF(
            gyr=d.gyro, acc=d.accel, frequency=spec.rate_hz, q0=q0,
            noises=[spec.gyro_sample_std**2, acc_var_norm, 0.8**2]).Q,
    }
    scores: dict[str, list[dict]] = {k: [] for k in ["shell_ekf", *filters]}
    for r in range(runs):
        data = imu_data(truth, spec, PAPER_BALL, seed + r)
        est_run = ShellEstimator(spec, EncoderSpec(), PAPER_BALL, est, dt=dt, quat0=q0,
                                 position0=truth.pos[0],
                                 omega0=_rot(q0).apply(data.gyro[0]))
        q_e = np.empty((len(t), 4))
        w_e = np.empty((len(t), 3))
        for k in range(len(t)):
            if k:
                est_run.predict(dt)
            est_run.update_imu(data.gyro[k], data.accel[k], t[k])
            e = est_run.estimate()
            q_e[k], w_e[k] = e.quat, e.omega
        scores["shell_ekf"].append(_scores(q_e, w_e, truth, mask))
        for name, make in filters.items():
            Q = make(data)
            w = _rot(Q).apply(data.gyro)  # no rate estimate of their own: gyro to world
            scores[name].append(_scores(Q, w, truth, mask))
    table = {name: {k: float(np.mean([s[k] for s in v])) for k in v[0]}
             for name, v in scores.items()}
    best = min((n for n in table if n != "shell_ekf"), key=lambda n: table[n]["tilt_rmse_rad"])
    return {
        "name": "ekf_vs_ahrs", "runs": runs, "duration_s": duration, "magnetometer": False,
        "rmse": {n: {k: float(f"{v:.3e}") for k, v in s.items()} for n, s in table.items()},
        "best_ahrs_tilt": best,
        "tilt_ratio_best_ahrs_over_ekf": round(
            table[best]["tilt_rmse_rad"] / table["shell_ekf"]["tilt_rmse_rad"], 2),
    }


def timing_study(iters: int, spec: ImuSpec, est: EstimatorParams) -> list[dict]:
    dt = 1.0 / spec.rate_hz
    t = np.arange(0.0, iters * dt, dt)
    truth = circle_truth(t, PAPER_BALL.R, start_quat())
    data = imu_data(truth, spec, PAPER_BALL, 7)
    estimator = ShellEstimator(spec, EncoderSpec(), PAPER_BALL, est, dt=dt,
                               quat0=truth.quat[0], omega0=truth.omega[0])
    gyro = [np.ascontiguousarray(g) for g in data.gyro]
    accel = [np.ascontiguousarray(a) for a in data.accel]
    for k in range(200):  # compile and warm up
        estimator.predict(dt)
        estimator.update_imu(gyro[k], accel[k], t[k])
    both = np.empty(iters - 200)
    pred = np.empty(iters - 200)
    upd = np.empty(iters - 200)
    clock = time.perf_counter_ns
    for i, k in enumerate(range(200, iters)):
        t0 = clock()
        estimator.predict(dt)
        t1 = clock()
        estimator.update_imu(gyro[k], accel[k], t[k])
        t2 = clock()
        pred[i], upd[i], both[i] = (t1 - t0) / 1e3, (t2 - t1) / 1e3, (t2 - t0) / 1e3
    out = []
    for name, v in (("ekf_predict_update", both), ("ekf_predict", pred),
                    ("ekf_update_imu", upd)):
        out.append({"name": name, "p50_us": round(float(np.percentile(v, 50)), 2),
                    "p99_us": round(float(np.percentile(v, 99)), 2),
                    "max_us": round(float(v.max()), 1), "n": int(v.size)})
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=50, help="Monte-Carlo runs for NEES")
    parser.add_argument("--duration", type=float, default=10.0, help="run length [s]")
    parser.add_argument("--anchor-runs", type=int, default=3, help="runs for the ahrs study")
    parser.add_argument("--timing-iters", type=int, default=20000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=None, help="also write the lines here")
    parser.add_argument("--nees-jerk-psd", type=float, nargs="*", default=[100.0, 4.0],
                        help="angular_jerk_psd values for the NEES study (first = default)")
    parser.add_argument("--closed-loop", type=float, default=20.0, metavar="SECONDS",
                        help="closed-loop run length on ball_robot (0 = skip)")
    args = parser.parse_args(argv)
    spec = ImuSpec()
    est = EstimatorParams()
    lines = [*timing_study(args.timing_iters, spec, est)]
    lines += [nees_study(args.runs, args.duration, args.seed, spec,
                         dataclasses.replace(est, angular_jerk_psd=q))
              for q in args.nees_jerk_psd]
    lines.append(anchors_study(args.anchor_runs, args.duration, args.seed + 500, spec, est))
    if args.closed_loop > 0:
        lines += [closed_loop_run("ball_robot", args.closed_loop, 1, radius=r)
                  for r in ("model", "calibrated", "plant")]
    text = "\n".join(json.dumps(line) for line in lines)
    print(text, flush=True)
    if args.out is not None:
        args.out.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
