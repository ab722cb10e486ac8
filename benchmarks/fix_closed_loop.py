"""Closed loop with position fixes: the law fed by the EKF on a plant that slips.

The offline simulator runs the scenario's law on its TRUE plant (``[plant]``) with the
contact of ``hil_bench.plant.slip`` (``--mu``, ``--creep``); every period the emulator's
IMU and encoder models sample the plant (the IMU sees the slipping centre's
acceleration), and the emulator's localizer model (``hil_bench.emulator.localizer``:
rate, latency, noise, outliers) samples the true contact point. The estimator is the
controller's: ``ShellEstimator`` with the design radius scale 1 (uncalibrated) wrapped in
``PositionFixFilter`` with the radius-scale state (``--no-fixes``: dead reckoning only;
``--as-if-now``: the same fixes applied with age 0, i.e. as if current).

Prints one JSON line ``fix_closed_loop`` per run: the true tracking error (true state
against the reference, RMS over the last quarter ``rms_e_tail``), the estimate's error
against the truth (RMS, tail, max, at the end), the fix counters, the estimated radius
scale and the time slipping. ``--figure F`` plots the runs' true and estimate errors.

Usage: ``python benchmarks/fix_closed_loop.py [--scenario hil_demo] [--duration 600]
[--rate 50] [--latency 0.04] [--noise 0.005] [--outliers 0] [--mu 0.3] [--creep 0]
[--seed 1] [--compare none,latency0,latency80,now80] [--figure out.png]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from typing import Any

import numpy as np
from ekf_closed_loop import TorqueTap

from firmware_py.config.localizer import LocalizerParams
from firmware_py.config.sensors import EncoderSpec, EstimatorParams, ImuSpec
from firmware_py.estimation import ShellEstimator
from firmware_py.estimation.fix import PositionFixFilter
from firmware_py.model.kinematics import quat_to_chart
from hil_bench.emulator.localizer import LocalizerModel, LocalizerSimConfig
from hil_bench.emulator.sensors import EncoderModel, ImuModel
from hil_bench.plant.slip import slip_deriv, slip_rk4
from hil_bench.scenario import load_scenario, scenario_path
from hil_bench.sim import build_law, make_adapter, simulate


class SlipAdapter:
    """The scenario's ball adapter with a friction-limited contact: the slip velocity is
    kept here between the simulator's calls (it integrates one span at a time)."""

    def __init__(self, base: Any, mu: float, creep: float) -> None:
        self._base = base
        self.mu = mu
        self.creep = creep
        self.s = np.zeros(2)
        self.slipping_steps = 0
        self.steps = 0
        self._dy = np.empty(15)
        self.ac = np.zeros(3)

    def _ys(self, y: np.ndarray) -> np.ndarray:
        return np.concatenate([y, self.s])

    def rk4(self, y, t, tau, h, n):
        out = slip_rk4(self._ys(y), t, np.ascontiguousarray(tau, dtype=float), h, n,
                       self._base.pv, self._base.ext, self._base.dist, self.mu, self.creep)
        self.s = out[13:15].copy()
        self.steps += 1
        self.slipping_steps += int(self.s[0] != 0.0 or self.s[1] != 0.0)
        return out[:13].copy()

    def deriv(self, y, t, tau):
        tau = np.asarray(tau, dtype=float)
        slip_deriv(self._ys(y), t, float(tau[0]), float(tau[1]), self._base.pv, self._base.ext,
                   self._base.dist, self.mu, self.creep, self._dy, self.ac)
        return self._dy[:13].copy()

    def __getattr__(self, name: str) -> Any:
        return getattr(self._base, name)


class FixAdapter:
    """``measure`` answers with the estimate (IMU, encoders and fixes fused)."""

    def __init__(self, plant: SlipAdapter, tap: TorqueTap, sc: Any, h: float, seed: int,
                 loc: LocalizerSimConfig | None, as_if_now: bool, radius_state: bool) -> None:
        self._plant = plant
        self._tap = tap
        self._h = h
        self._k = 0
        imu = sc.imu or ImuSpec()
        enc = sc.encoders or EncoderSpec()
        self.imu_model = ImuModel(imu, R=sc.plant.params.R, g=sc.plant.params.g, seed=seed)
        self.enc_model = EncoderModel(enc, seed=seed + 1)
        est = dataclasses.replace(sc.estimator or EstimatorParams(), rolling_radius_scale=1.0)
        shell = ShellEstimator(imu, enc, sc.model, est, dt=h)
        self.estimator = PositionFixFilter(shell, LocalizerParams(radius_state=radius_state))
        self.loc = LocalizerModel(loc) if loc is not None else None
        self.as_if_now = as_if_now
        self.est_err: list[float] = []
        self.faults: list[str] = []
        self.fix_s = 0.0

    def measure(self, y: np.ndarray) -> np.ndarray:
        t = self._k * self._h
        est = self.estimator
        if self._k == 0:
            est.reset(y[2:6], y[0:2], y[6:9])
        else:
            est.predict(self._h)
        d = self._plant.deriv(y, t, self._tap.tau)
        s = self.imu_model.measure(y[2:6], y[6:9], d[6:9], self._plant.ac)
        est.update_imu(s.gyro, s.accel, t)
        q_m, dq_m = self.enc_model.measure(y[9:11], y[11:13])
        est.update_encoders(q_m, dq_m, t)
        if self.loc is not None:
            for f in self.loc.step(t, y[0:2]):
                t0 = time.perf_counter()
                est.update_fix(f.x, f.y, f.std, 0.0 if self.as_if_now else f.age)
                self.fix_s += time.perf_counter() - t0
        e = est.estimate()
        if not e.health.ok and not self.faults:
            self.faults.append(f"t={t:.3f}: {e.health.fault_reason}")
        self._k += 1
        self.est_err.append(float(np.hypot(*(e.position - y[0:2]))))
        m = np.empty(12)
        m[0:2] = e.position
        m[2:5] = quat_to_chart(np.ascontiguousarray(e.quat))
        m[5:8] = e.omega
        m[8:10] = e.q
        m[10:12] = e.dq
        return m

    def __getattr__(self, name: str) -> Any:
        return getattr(self._plant, name)


def run_one(sc: Any, duration: float, seed: int, loc: LocalizerSimConfig | None,
            mu: float, creep: float, as_if_now: bool = False, radius_state: bool = True,
            label: str = "") -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """One closed loop; (JSON record, time series for the figure)."""
    opts = sc.sim
    h = 1.0 / opts.control_hz
    law = build_law(sc, None, opts.control_hz)
    base = make_adapter(sc)
    z0 = law.reset()
    y0 = base.initial(sc.initial, law.reference.at(0.0), law, z0)
    tap = TorqueTap(law)
    plant = SlipAdapter(base, mu, creep)
    adapter = FixAdapter(plant, tap, sc, h, seed, loc, as_if_now, radius_state)
    wall0 = time.perf_counter()
    res = simulate(tap, adapter, y0, duration, opts, name=sc.scenario.name)
    wall = time.perf_counter() - wall0
    true_meas = np.array([base.measure(y) for y in res.plant])
    e_true = np.array([base.error(r, m) for r, m in zip(res.ref, true_meas, strict=True)])
    pos = np.hypot(e_true[:, 0], e_true[:, 1])
    tail = res.t >= 0.75 * res.t[-1]
    est_err = np.asarray(adapter.est_err)
    t_est = np.arange(est_err.size) * h
    est_tail = t_est >= 0.75 * t_est[-1]
    st = adapter.estimator.fix_status()
    rec = {
        "name": "fix_closed_loop", "run": label, "scenario": sc.scenario.name,
        "duration_s": duration, "seed": seed, "mu": mu, "creep": creep,
        "localizer": None if loc is None else {
            "rate_hz": loc.rate_hz, "latency_s": loc.latency_s, "noise_std_m": loc.noise_std_m,
            "outlier_fraction": loc.outlier_fraction, "outlier_m": loc.outlier_m},
        "as_if_now": as_if_now, "radius_state": radius_state,
        "completed": bool(res.completed), "reason": res.reason,
        "rms_e_tail_m": float(np.sqrt(np.mean(pos[tail] ** 2))),
        "rms_e_m": float(np.sqrt(np.mean(pos**2))),
        "est_err_rms_m": float(np.sqrt(np.mean(est_err**2))),
        "est_err_rms_tail_m": float(np.sqrt(np.mean(est_err[est_tail] ** 2))),
        "est_err_max_after_3s_m": (float(est_err[t_est >= 3.0].max())
                                   if t_est[-1] >= 3.0 else None),
        "est_err_final_m": float(est_err[-1]),
        "fixes": dataclasses.asdict(st),
        "outliers_injected": adapter.loc.outliers if adapter.loc is not None else 0,
        "slipping_fraction": plant.slipping_steps / max(plant.steps, 1),
        "estimator_faults": adapter.faults,
        "gyro_reacquired": adapter.estimator.base.counts["gyro_reacquired"],
        "update_fix_mean_us": (adapter.fix_s / max(st.accepted + st.rejected_gate, 1)) * 1e6,
        "wall_s": round(wall, 1),
    }
    return rec, {"t": res.t, "track": pos, "t_est": t_est, "est": est_err}


def _figure(path: str, series: dict[str, dict[str, np.ndarray]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    for label, s in series.items():
        axes[0].plot(s["t_est"], s["est"] * 1e3, label=label, lw=0.8)
        axes[1].plot(s["t"], s["track"] * 1e3, label=label, lw=0.8)
    axes[0].set(ylabel="|estimate - true| [mm]", yscale="log",
                title="Position estimate error and true tracking error")
    axes[1].set(xlabel="t [s]", ylabel="|reference - true| [mm]", yscale="log")
    for ax in axes:
        ax.legend()
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="hil_demo")
    parser.add_argument("--duration", type=float, default=600.0)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--rate", type=float, default=50.0)
    parser.add_argument("--latency", type=float, default=0.04)
    parser.add_argument("--noise", type=float, default=0.005)
    parser.add_argument("--outliers", type=float, default=0.0)
    parser.add_argument("--mu", type=float, default=0.3)
    parser.add_argument("--creep", type=float, default=0.0)
    parser.add_argument("--initial-error", type=float, default=0.0,
                        help="the robot starts this far [m] along u_b from where the "
                             "controller believes it is")
    parser.add_argument("--no-radius-state", action="store_true")
    parser.add_argument("--compare", default="none",
                        help="extra runs, comma-separated: none (no fixes), latency0, "
                             "latency80, now80 (80 ms fixes applied as if current)")
    parser.add_argument("--skip-main", action="store_true",
                        help="only the --compare runs")
    parser.add_argument("--series", default=None,
                        help="save the runs' error series to this .npz (for --plot)")
    parser.add_argument("--plot", nargs="*", default=None, metavar="NPZ",
                        help="only draw --figure from saved series files")
    parser.add_argument("--figure", default=None)
    args = parser.parse_args(argv)
    if args.plot is not None:
        series = {}
        for path in args.plot:
            with np.load(path, allow_pickle=False) as data:
                for label in sorted({k.split("|")[0] for k in data.files}):
                    series[label] = {f: data[f"{label}|{f}"] for f in ("t", "track", "t_est",
                                                                        "est")}
        _figure(args.figure, series)
        return 0
    sc = load_scenario(scenario_path(args.scenario))
    if args.initial_error:
        e0 = [-args.initial_error, 0.0, 0.0, 0.0, 0.0]
        sc = dataclasses.replace(sc, initial=dataclasses.replace(sc.initial, error=tuple(e0)))
    loc = LocalizerSimConfig(rate_hz=args.rate, latency_s=args.latency, noise_std_m=args.noise,
                             outlier_fraction=args.outliers, seed=args.seed + 100)
    runs: list[tuple[str, LocalizerSimConfig | None, bool]] = [] if args.skip_main else [
        (f"fixes {args.rate:g} Hz, {args.latency * 1e3:g} ms", loc, False)]
    for extra in filter(None, args.compare.split(",")):
        if extra == "none":
            runs.append(("no fixes (dead reckoning)", None, False))
        elif extra == "latency0":
            runs.append(("fixes, 0 ms", dataclasses.replace(loc, latency_s=0.0), False))
        elif extra == "latency80":
            runs.append(("fixes, 80 ms", dataclasses.replace(loc, latency_s=0.08), False))
        elif extra == "now80":
            runs.append(("fixes, 80 ms as if current", dataclasses.replace(loc, latency_s=0.08),
                         True))
        else:
            parser.error(f"--compare: unknown run {extra!r}")
    series = {}
    for label, cfg, now in runs:
        rec, s = run_one(sc, args.duration, args.seed, cfg, args.mu, args.creep, now,
                         not args.no_radius_state, label)
        print(json.dumps(rec), flush=True)
        series[label] = s
    if args.series:
        np.savez(args.series, **{f"{label}|{f}": v for label, s in series.items()
                                 for f, v in s.items()})
    if args.figure:
        _figure(args.figure, series)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
