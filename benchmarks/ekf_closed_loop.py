"""Closed loop: the scenario's law fed by the shell EKF versus fed by the true state.

The offline simulator (``hil_bench.sim.simulate``) asks its system adapter for the law's
measured state once per control period.  ``EstimatedBallAdapter`` answers with the
estimator's output instead of the truth: every period it samples the emulator's IMU and
encoder models (``hil_bench.emulator.sensors``) on the true plant state, runs
``ShellEstimator.predict`` / ``update_imu`` / ``update_encoders`` and returns
``(position, chart, world omega, q, dq)`` from the estimate.  The IMU's angular
acceleration input is the plant's own ``omega'`` under the torque held over the period
that just ended (captured by ``TorqueTap`` around the law).

The estimator uses the controller's model parameters (``[model]``, e.g. R = 0.2 m), the
plant its true ones (``[plant]``): dead-reckoned position inherits the radius mismatch.
``--radius plant`` gives the estimator the plant's radius to separate that effect;
``--radius calibrated`` first runs the deployment's calibration roll
(``calibration_roll``: straight line of scenarios/radius_roll.toml, the tape read to
1 mm, ``firmware_py.estimation.calibration``) and runs the loop with the
``rolling_radius_scale`` it measured.

Prints one JSON line ``ekf_closed_loop`` with both runs' metrics and their ratio.
Usage: ``python benchmarks/ekf_closed_loop.py [--scenario ball_robot] [--duration 20]
[--radius model|plant|calibrated] [--seed N]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from typing import Any

import numpy as np
from ahrs.filters import EKF as AhrsEKF
from ahrs.filters import Madgwick, Mahony

from firmware_py.config.sensors import EncoderSpec, EstimatorParams, ImuSpec
from firmware_py.estimation import ShellEstimator
from firmware_py.estimation.calibration import (
    ImuSample,
    calibrate_rolling_radius,
    dead_reckon_roll,
)
from firmware_py.model.kinematics import quat_to_chart
from hil_bench.emulator.sensors import EncoderModel, ImuModel, quat_matrix
from hil_bench.scenario import load_scenario, scenario_path
from hil_bench.sim import build_law, make_adapter, simulate


class TorqueTap:
    """The law, with the last torque it returned kept for the sensor models."""

    def __init__(self, law: Any) -> None:
        self._law = law
        self.tau = np.zeros(2)

    def step(self, t: float, meas: np.ndarray, z: np.ndarray):
        tau, z_new, diag = self._law.step(t, meas, z)
        self.tau = np.asarray(tau, dtype=float).copy()
        return tau, z_new, diag

    def __getattr__(self, name: str) -> Any:
        return getattr(self._law, name)


class EstimatedBallAdapter:
    """A ball system adapter whose ``measure`` is the estimator's output (module docstring)."""

    def __init__(self, base: Any, tap: TorqueTap, scenario: Any, h: float, seed: int,
                 true_radius: bool = False, rolling_radius_scale: float | None = None) -> None:
        self._base = base
        self._tap = tap
        self._h = h
        self._k = 0
        plant = scenario.plant.params
        imu = scenario.imu or ImuSpec()
        enc = scenario.encoders or EncoderSpec()
        self.imu_model = ImuModel(imu, R=plant.R, g=plant.g, seed=seed)
        self.enc_model = EncoderModel(enc, seed=seed + 1)
        params = (dataclasses.replace(scenario.model, R=plant.R) if true_radius
                  else scenario.model)
        est_params = scenario.estimator or EstimatorParams()
        if rolling_radius_scale is not None:
            est_params = dataclasses.replace(est_params,
                                             rolling_radius_scale=rolling_radius_scale)
        self.estimator = ShellEstimator(imu, enc, params, est_params, dt=h)
        self.faults: list[str] = []
        self.tilt_err: list[float] = []
        self.pos_err: list[float] = []
        self.samples: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # gyro, accel, q

    def measure(self, y: np.ndarray) -> np.ndarray:
        t = self._k * self._h
        quat, omega = y[2:6], y[6:9]
        est = self.estimator
        if self._k == 0:
            est.reset(quat, y[0:2], omega)  # aligned at start (at rest on the reference)
        else:
            est.predict(self._h)
        alpha = self._base.deriv(y, t, self._tap.tau)[6:9]
        s = self.imu_model.measure(quat, omega, alpha)
        est.update_imu(s.gyro, s.accel, t)
        self.samples.append((s.gyro, s.accel, np.array(quat)))
        q_m, dq_m = self.enc_model.measure(y[9:11], y[11:13])
        est.update_encoders(q_m, dq_m, t)
        e = est.estimate()
        if not e.health.ok and not self.faults:
            self.faults.append(f"t={t:.3f}: {e.health.fault_reason}")
        self._k += 1
        up_true = quat_matrix(quat)[2]
        up_est = quat_matrix(e.quat)[2]
        self.tilt_err.append(float(np.arccos(min(1.0, float(up_true @ up_est)))))
        self.pos_err.append(float(np.hypot(*(e.position - y[0:2]))))
        m = np.empty(12)
        m[0:2] = e.position
        m[2:5] = quat_to_chart(np.ascontiguousarray(e.quat))
        m[5:8] = e.omega
        m[8:10] = e.q
        m[10:12] = e.dq
        return m

    def __getattr__(self, name: str) -> Any:
        return getattr(self._base, name)


def _ahrs_tilt(samples: list, rate_hz: float) -> dict[str, float]:
    """Tilt RMSE of ahrs' filters on the closed loop's own IMU samples (true start)."""
    gyr = np.array([s[0] for s in samples])
    acc = np.array([s[1] for s in samples])
    q_true = np.array([s[2] for s in samples])
    q0 = q_true[0] / np.linalg.norm(q_true[0])
    runs = {
        "madgwick": Madgwick(gyr=gyr, acc=acc, frequency=rate_hz, q0=q0, gain=0.033).Q,
        "mahony_kp0.3": Mahony(gyr=gyr, acc=acc, frequency=rate_hz, q0=q0, k_P=0.3,
                               k_I=0.05).Q,
        "ahrs_ekf": AhrsEKF(gyr=gyr, acc=acc, frequency=rate_hz, q0=q0).Q,
    }
    up_t = np.array([quat_matrix(q)[2] for q in q_true])
    out = {}
    for name, Q in runs.items():
        up = np.array([quat_matrix(q)[2] for q in Q])
        tilt = np.arccos(np.clip(np.sum(up * up_t, axis=1), -1.0, 1.0))
        out[name] = float(np.sqrt(np.mean(tilt**2)))
    return out


def _ekf_loop(sc: Any, duration: float, seed: int, true_radius: bool = False,
              rolling_radius_scale: float | None = None):
    """One closed loop of ``sc`` with the law fed by the estimator; (result, base, adapter)."""
    opts = sc.sim
    h = 1.0 / opts.control_hz
    law = build_law(sc, None, opts.control_hz)
    base = make_adapter(sc)
    z0 = law.reset()
    y0 = base.initial(sc.initial, law.reference.at(0.0), law, z0)
    tap = TorqueTap(law)
    adapter = EstimatedBallAdapter(base, tap, sc, h, seed, true_radius, rolling_radius_scale)
    res = simulate(tap, adapter, y0, duration, opts, name=sc.scenario.name)
    return res, base, adapter


def calibration_roll(scenario_name: str = "radius_roll", seed: int = 101,
                     tape_resolution_m: float = 1e-3) -> dict[str, Any]:
    """The radius calibration as a deployer does it (docs/estimation.md): the EKF-fed
    robot rolls the straight line of ``scenario_name`` from rest; its IMU samples are
    dead-reckoned by a fresh estimator (``dead_reckon_roll``) and compared with the true
    displacement read to the tape's resolution (``calibrate_rolling_radius``)."""
    sc = load_scenario(scenario_path(scenario_name))
    res, base, adapter = _ekf_loop(sc, sc.scenario.duration_s, seed)
    if not res.completed:
        raise RuntimeError(f"calibration roll did not complete: {res.reason}")
    h = 1.0 / sc.sim.control_hz
    samples = [ImuSample(k * h, g, a) for k, (g, a, _q) in enumerate(adapter.samples)]
    estimator = ShellEstimator(sc.imu or ImuSpec(), sc.encoders or EncoderSpec(), sc.model,
                               sc.estimator or EstimatorParams(), dt=h)
    track = dead_reckon_roll(estimator, samples)
    true_d = float(np.hypot(*(res.plant[-1][0:2] - res.plant[0][0:2])))
    tape = round(true_d / tape_resolution_m) * tape_resolution_m
    cal = calibrate_rolling_radius(track, tape, tape_resolution_m / math.sqrt(12.0),
                                   sc.model.R)
    return {"scenario": scenario_name, "completed": bool(res.completed),
            "true_displacement_m": true_d, "tape_m": tape, **cal.as_dict(),
            "plant_radius_m": sc.plant.params.R,
            "radius_error_rel": cal.radius_m / sc.plant.params.R - 1.0}


def run(scenario_name: str, duration: float, seed: int, radius: str = "model") -> dict:
    """Both closed loops of ``scenario_name``; ``radius`` is the estimator's rolling
    radius: ``model`` (design R), ``plant`` (the truth, isolates the mismatch) or
    ``calibrated`` (from :func:`calibration_roll`)."""
    sc = load_scenario(scenario_path(scenario_name))
    opts = sc.sim
    out: dict[str, Any] = {"name": "ekf_closed_loop", "scenario": scenario_name,
                           "duration_s": duration, "estimator_radius": radius}
    scale = None
    if radius == "calibrated":
        out["calibration"] = cal = calibration_roll()
        scale = cal["scale"]
    for label in ("true_state", "ekf"):
        if label == "ekf":
            res, base, adapter = _ekf_loop(sc, duration, seed, radius == "plant", scale)
            est_faults = adapter.faults
            out["estimator_rolling_radius_m"] = adapter.estimator.rolling_radius
            out["estimator_tilt_rmse_rad"] = float(np.sqrt(np.mean(np.square(adapter.tilt_err))))
            out["ahrs_tilt_rmse_rad_same_samples"] = _ahrs_tilt(adapter.samples,
                                                                opts.control_hz)
            out["estimator_final_position_error_m"] = adapter.pos_err[-1]
        else:
            law = build_law(sc, None, opts.control_hz)
            base = make_adapter(sc)
            z0 = law.reset()
            y0 = base.initial(sc.initial, law.reference.at(0.0), law, z0)
            res = simulate(law, base, y0, duration, opts, name=sc.scenario.name)
            est_faults = []
        # tracking error of the TRUE state against the reference, for both runs
        true_meas = np.array([base.measure(y) for y in res.plant])
        e_true = np.array([base.error(r, m) for r, m in zip(res.ref, true_meas, strict=True)])
        pos = np.hypot(e_true[:, 0], e_true[:, 1])
        tail = res.t >= 0.75 * res.t[-1] if res.t.size else np.zeros(0, bool)
        out[label] = {
            "completed": bool(res.completed), "reason": res.reason,
            "true_pos_err_rms_m": float(np.sqrt(np.mean(pos**2))),
            "true_pos_err_rms_tail_m": float(np.sqrt(np.mean(pos[tail] ** 2))),
            "true_orient_err_rms_rad": float(np.sqrt(np.mean(e_true[:, 2:5] ** 2))),
            "max_abs_tau": float(res.max_abs_tau), "estimator_faults": est_faults,
            "wall_s": round(float(res.wall_s), 1),
        }
    a, b = out["true_state"], out["ekf"]
    out["ratio_pos_rms_ekf_over_true"] = round(b["true_pos_err_rms_m"] / a["true_pos_err_rms_m"], 2)
    out["ratio_pos_rms_tail_ekf_over_true"] = round(
        b["true_pos_err_rms_tail_m"] / a["true_pos_err_rms_tail_m"], 2)
    out["ratio_orient_rms_ekf_over_true"] = round(
        b["true_orient_err_rms_rad"] / a["true_orient_err_rms_rad"], 2)
    out["met"] = bool(out["ratio_pos_rms_ekf_over_true"] <= 2.0)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="ball_robot")
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--radius", choices=("model", "plant", "calibrated"), default="model",
                        help="estimator's rolling radius: the design R (default), the "
                             "plant's (isolates the mismatch) or from a calibration roll")
    parser.add_argument("--true-radius", dest="radius", action="store_const", const="plant",
                        help="same as --radius plant")
    args = parser.parse_args(argv)
    print(json.dumps(run(args.scenario, args.duration, args.seed, args.radius)),
          flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
