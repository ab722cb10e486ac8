"""Online rolling-radius estimate (``firmware_py.estimation.radius``): accuracy, honesty of
its standard deviation, closed-loop effect and cost.

Closed loop (``ball_robot`` by default): the law fed by the shell EKF as in
``ekf_closed_loop.py``, whose ``EstimatedBallAdapter`` is extended here: after each
period's ``measure`` the radius estimator takes that period's IMU sample (sensor-frame
gyro and accel from ``samples[-1]``; the true quaternion there is used for nothing but
the tilt metric of the parent) with the EKF's attitude and biases, and, in the ``feed``
modes, its estimate becomes ``ShellEstimator.rolling_radius``.  Modes:

* ``off``: estimator runs, EKF keeps the model radius (the open-loop estimate);
* ``feed``: estimate fed back every period;
* ``feed_rescale``: fed back, and the dead-reckoned position is re-scaled to the new
  radius (``p = p0 + R_hat D`` with ``D`` the integral of ``(omega_y, -omega_x)`` of the
  EKF's world rate), which needs a write to the EKF's position (no public hook yet).

``--model-radius model`` runs the estimator from the scenario's model radius (0.20 m
against the plant's 0.21 m); ``plant`` starts it at the plant's radius (it must stay).

Kinematic (``--kinematic``): the circle of ``ekf_circle.py`` with two angular-
acceleration sinusoids (the scenario's floor bumps, 0.5 rad/s^2 at 4.4 and 8.2 rad/s) or
without them (``--no-bumps``: the steady circle), open loop, sampled by the emulator's
IMU model; the radius estimator is run on the true attitude and biases and on the EKF's.

JSON lines: ``radius_closed_loop`` (one per seed, radius mode and feed mode),
``radius_closed_loop_summary``, ``radius_kinematic``, ``radius_timing``.
Usage: ``python benchmarks/radius_online.py [--seeds 1 2 3 4 5] [--duration 60]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))

from ekf_closed_loop import EstimatedBallAdapter, TorqueTap  # noqa: E402

from firmware_py.config.sensors import EncoderSpec, EstimatorParams, ImuSpec  # noqa: E402
from firmware_py.estimation import ShellEstimator  # noqa: E402
from firmware_py.estimation.radius import RollingRadiusEstimator  # noqa: E402
from firmware_py.model.params import BallParams  # noqa: E402
from firmware_py.model.rotations import quat_integrate_world  # noqa: E402
from hil_bench.emulator.sensors import ImuModel, quat_matrix  # noqa: E402
from hil_bench.scenario import load_scenario, scenario_path  # noqa: E402
from hil_bench.sim import build_law, make_adapter, simulate  # noqa: E402

CHECKPOINTS = (2.0, 5.0, 10.0, 20.0, 40.0, 60.0)


class RadiusAdapter(EstimatedBallAdapter):
    """``EstimatedBallAdapter`` plus the online radius estimator (module docstring)."""

    def __init__(self, base: Any, tap: TorqueTap, scenario: Any, h: float, seed: int,
                 true_radius: bool = False, feed: str = "feed",
                 radius_kwargs: dict | None = None, feed_std_max: float = math.inf) -> None:
        super().__init__(base, tap, scenario, h, seed, true_radius)
        est = self.estimator
        spec = est.imu
        self.feed = feed
        self.feed_std_max = feed_std_max
        self.radius = RollingRadiusEstimator(
            est.rolling_radius, h, spec.lever_arm,
            mount=quat_matrix(np.asarray(spec.mount_quat, float)),
            gyro_noise_std=spec.gyro_sample_std, g=est.params.g, **(radius_kwargs or {}))
        self.history: list[tuple[float, float, float]] = []  # t, radius, std
        self._odo = np.zeros(2)      # integral of (omega_y, -omega_x) [rad]
        self._prev_roll: np.ndarray | None = None
        self.radius_us: list[float] = []

    def measure(self, y: np.ndarray) -> np.ndarray:
        k = self._k
        m = super().measure(y)
        est = self.estimator
        gyro, accel, _quat_true = self.samples[-1]
        e = est.estimate()
        roll = np.array([e.omega[1], -e.omega[0]])
        if self._prev_roll is not None:
            self._odo += 0.5 * self._h * (roll + self._prev_roll)
        self._prev_roll = roll
        if e.health.ok:
            t0 = time.perf_counter_ns()
            self.radius.update(gyro, accel, e.quat, e.gyro_bias, e.accel_bias)
            self.radius_us.append((time.perf_counter_ns() - t0) / 1e3)
        r_new = self.radius.radius
        if self.feed != "off" and self.radius.std <= self.feed_std_max:
            r_old = est.rolling_radius
            if self.feed == "feed_rescale":
                est.ekf.nominal[16:18] += (r_new - r_old) * self._odo
            est.rolling_radius = r_new
        self.history.append((k * self._h, r_new, self.radius.std))
        return m


def _metrics(base: Any, res: Any) -> dict:
    true_meas = np.array([base.measure(y) for y in res.plant])
    e_true = np.array([base.error(r, m) for r, m in zip(res.ref, true_meas, strict=True)])
    pos = np.hypot(e_true[:, 0], e_true[:, 1])
    out = {"completed": bool(res.completed), "reason": res.reason,
           "true_pos_err_rms_m": float(np.sqrt(np.mean(pos**2)))}
    first20 = res.t <= 20.0 + 1e-9
    out["true_pos_err_rms_first20_m"] = float(np.sqrt(np.mean(pos[first20] ** 2)))
    return out


def _setup(sc: Any):
    opts = sc.sim
    law = build_law(sc, None, opts.control_hz)
    base = make_adapter(sc)
    z0 = law.reset()
    y0 = base.initial(sc.initial, law.reference.at(0.0), law, z0)
    return opts, law, base, y0


def true_state_run(sc: Any, duration: float) -> dict:
    opts, law, base, y0 = _setup(sc)
    res = simulate(law, base, y0, duration, opts, name=sc.scenario.name)
    return _metrics(base, res)


def closed_loop(sc: Any, duration: float, seed: int, radius_mode: str, feed: str,
                baseline: dict, radius_kwargs: dict | None = None,
                feed_std_max: float = math.inf) -> dict:
    opts, law, base, y0 = _setup(sc)
    h = 1.0 / opts.control_hz
    tap = TorqueTap(law)
    adapter = RadiusAdapter(base, tap, sc, h, seed, true_radius=radius_mode == "plant",
                            feed=feed, radius_kwargs=radius_kwargs, feed_std_max=feed_std_max)
    res = simulate(tap, adapter, y0, duration, opts, name=sc.scenario.name)
    met = _metrics(base, res)
    hist = np.array(adapter.history)
    r_true = sc.plant.params.R
    at = {}
    for tc in CHECKPOINTS:
        if tc <= hist[-1, 0] + 1e-9:
            i = int(np.searchsorted(hist[:, 0], tc - 1e-9))
            i = min(i, len(hist) - 1)
            at[f"{tc:g}"] = {"radius_m": round(float(hist[i, 1]), 5),
                             "std_m": round(float(hist[i, 2]), 5),
                             "err_over_std": round(float((hist[i, 1] - r_true) / hist[i, 2]), 2)}
    tail = hist[hist[:, 0] >= 20.0, 1]
    us = np.array(adapter.radius_us[200:])
    return {
        "name": "radius_closed_loop", "scenario": sc.scenario.name, "seed": seed,
        "duration_s": duration, "radius_start": radius_mode, "feed": feed,
        "feed_std_max_m": feed_std_max if math.isfinite(feed_std_max) else None,
        "radius_start_m": float(hist[0, 1]) if len(hist) else None,
        "plant_radius_m": r_true, "at": at,
        "radius_range_after_20s_m": ([round(float(tail.min()), 5), round(float(tail.max()), 5)]
                                     if tail.size else None),
        "ekf": met, "true_state": baseline,
        "ratio_pos_rms_ekf_over_true": round(met["true_pos_err_rms_m"]
                                             / baseline["true_pos_err_rms_m"], 3),
        "ratio_pos_rms_first20": round(met["true_pos_err_rms_first20_m"]
                                       / baseline["true_pos_err_rms_first20_m"], 3),
        "estimator_final_position_error_m": round(adapter.pos_err[-1], 4),
        "estimator_faults": adapter.faults, "radius_counts": adapter.radius.counts,
        "radius_update_us_p50": round(float(np.percentile(us, 50)), 2) if us.size else None,
    }


# -- kinematic data --------------------------------------------------------------------
BUMPS = ((0, 0.5, 4.4, 0.0), (1, 0.5, 8.2, 1.0))   # axis, amp [rad/s^2], freq [rad/s], phase


def kinematic_truth(duration: float, dt: float, bumps=BUMPS, c: float = math.pi / 10.0):
    """World omega = (cos c t, -sin c t, 0) plus ``amp/freq sin(freq t + phase)`` on the
    given axes; alpha its derivative; the attitude integrated with the midpoint rate."""
    t = np.arange(0.0, duration, dt)
    w = np.stack([np.cos(c * t), -np.sin(c * t), 0.0 * t], axis=1)
    a = c * np.stack([-np.sin(c * t), -np.cos(c * t), 0.0 * t], axis=1)
    for ax, amp, f, ph in bumps:
        w[:, ax] += amp / f * np.sin(f * t + ph)
        a[:, ax] += amp * np.cos(f * t + ph)
    q = np.empty((len(t), 4))
    q[0] = (1.0, 0.0, 0.0, 0.0)
    wm = np.empty(3)
    for k in range(1, len(t)):
        tm = t[k - 1] + 0.5 * dt
        wm[:] = (math.cos(c * tm), -math.sin(c * tm), 0.0)
        for ax, amp, f, ph in bumps:
            wm[ax] += amp / f * math.sin(f * tm + ph)
        q[k] = quat_integrate_world(q[k - 1], wm, dt)
    return t, q, w, a


def kinematic_run(duration: float, seed: int, r_plant: float, r_model: float, bumps,
                  feed: bool) -> dict:
    spec = ImuSpec()
    dt = spec.dt
    t, q, w, a = kinematic_truth(duration, dt, bumps)
    ball = BallParams(m=0.5, mp=1.0, R=r_model, l=0.15, g=9.81, Jpc=0.02)
    imu = ImuModel(spec, R=r_plant, g=9.81, seed=seed)
    est = ShellEstimator(spec, EncoderSpec(), ball, EstimatorParams(), dt=dt)
    mount = quat_matrix(np.asarray(spec.mount_quat, float))
    r_truth, r_ekf = (RollingRadiusEstimator(r_model, dt, spec.lever_arm, mount=mount,
                                             gyro_noise_std=spec.gyro_sample_std)
                      for _ in range(2))
    out: dict[str, Any] = {"name": "radius_kinematic", "seed": seed, "bumps": bool(bumps),
                           "plant_radius_m": r_plant, "model_radius_m": r_model,
                           "feed": feed, "on_true_attitude": {}, "on_ekf": {}}
    marks = {int(round(tc / dt)) - 1: tc for tc in CHECKPOINTS if tc <= duration}
    for k in range(len(t)):
        s = imu.measure(q[k], w[k], a[k])
        if k == 0:
            est.reset(q[0], (0.0, 0.0), w[0])
        else:
            est.predict(dt)
        est.update_imu(s.gyro, s.accel, t[k])
        e = est.estimate()
        r_truth.update(s.gyro, s.accel, q[k], imu.gyro_bias, imu.accel_bias)
        r_ekf.update(s.gyro, s.accel, e.quat, e.gyro_bias, e.accel_bias)
        if feed:
            est.rolling_radius = r_ekf.radius
        if k in marks:
            for key, r in (("on_true_attitude", r_truth), ("on_ekf", r_ekf)):
                out[key][f"{marks[k]:g}"] = {
                    "radius_m": round(r.radius, 5), "std_m": round(r.std, 5),
                    "err_over_std": round((r.radius - r_plant) / r.std, 2)}
    return out


def timing(iters: int = 20000) -> dict:
    spec = ImuSpec()
    dt = spec.dt
    t, q, w, a = kinematic_truth(iters * dt, dt)
    imu = ImuModel(spec, R=0.21, g=9.81, seed=3)
    samples = [imu.measure(q[k], w[k], a[k]) for k in range(len(t))]
    r = RollingRadiusEstimator(0.2, dt, spec.lever_arm)
    bg, ba = np.zeros(3), np.zeros(3)
    for k in range(200):
        r.update(samples[k].gyro, samples[k].accel, q[k], bg, ba)
    dts = np.empty(len(t) - 200)
    clock = time.perf_counter_ns
    for i, k in enumerate(range(200, len(t))):
        t0 = clock()
        r.update(samples[k].gyro, samples[k].accel, q[k], bg, ba)
        dts[i] = (clock() - t0) / 1e3
    return {"name": "radius_timing", "p50_us": round(float(np.percentile(dts, 50)), 2),
            "p99_us": round(float(np.percentile(dts, 99)), 2), "n": int(dts.size)}


def _summary(lines: list[dict]) -> list[dict]:
    out = []
    keys = sorted({(d["radius_start"], d["feed"]) for d in lines})
    for rs, fd in keys:
        grp = [d for d in lines if d["radius_start"] == rs and d["feed"] == fd]
        row: dict[str, Any] = {"name": "radius_closed_loop_summary", "radius_start": rs,
                               "feed": fd, "seeds": [d["seed"] for d in grp]}
        for tc in CHECKPOINTS:
            vals = [d["at"][f"{tc:g}"] for d in grp if f"{tc:g}" in d["at"]]
            if vals:
                err = np.array([v["radius_m"] for v in vals]) - grp[0]["plant_radius_m"]
                row[f"t{tc:g}"] = {
                    "max_abs_err_m": round(float(np.max(np.abs(err))), 5),
                    "mean_err_m": round(float(np.mean(err)), 5),
                    "mean_std_m": round(float(np.mean([v["std_m"] for v in vals])), 5),
                    "rms_err_over_std": round(float(np.sqrt(np.mean(
                        [v["err_over_std"] ** 2 for v in vals]))), 2)}
        row["ratio_pos_rms"] = [d["ratio_pos_rms_ekf_over_true"] for d in grp]
        row["ratio_pos_rms_first20"] = [d["ratio_pos_rms_first20"] for d in grp]
        out.append(row)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="ball_robot")
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    parser.add_argument("--model-radius", choices=["model", "plant"], nargs="+",
                        default=["model", "plant"])
    parser.add_argument("--feed", choices=["off", "feed", "feed_rescale"], nargs="+",
                        default=["off", "feed", "feed_rescale"])
    parser.add_argument("--kinematic", action="store_true",
                        help="open-loop kinematic study instead of the closed loop")
    parser.add_argument("--no-bumps", action="store_true",
                        help="kinematic: steady circle; closed loop: floor without bumps")
    parser.add_argument("--set", nargs="*", default=[], metavar="NAME=VALUE",
                        help="RollingRadiusEstimator keyword overrides, e.g. hp_hz=0.4")
    parser.add_argument("--timing", action="store_true", help="only the timing line")
    args = parser.parse_args(argv)
    kw = {k: float(v) for k, v in (item.split("=", 1) for item in args.set)}

    def emit(d: dict) -> None:
        print(json.dumps(d), flush=True)

    if args.timing:
        emit(timing())
        return 0
    if args.kinematic:
        bumps = () if args.no_bumps else BUMPS
        for seed in args.seeds:
            for r_model in (0.20, 0.21):
                for feed in (False, True):
                    emit(kinematic_run(args.duration, seed, 0.21, r_model, bumps, feed))
        return 0
    sc = load_scenario(scenario_path(args.scenario))
    if args.no_bumps:
        eff = sc.plant.effects
        eff = dataclasses.replace(eff, dist_amp=(0.0,) * len(eff.dist_amp))
        sc = dataclasses.replace(sc, plant=dataclasses.replace(sc.plant, effects=eff))
    baseline = true_state_run(sc, args.duration)
    lines = []
    for rs in args.model_radius:
        for fd in args.feed:
            for seed in args.seeds:
                d = closed_loop(sc, args.duration, seed, rs, fd, baseline, kw or None)
                lines.append(d)
                emit(d)
    for row in _summary(lines):
        emit(row)
    emit(timing())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
