"""Offline runs of the fix fusion on the kinematic circle (emulator IMU and localizer)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from firmware_py.config.localizer import LocalizerParams
from firmware_py.config.sensors import EncoderSpec, ImuSpec
from firmware_py.estimation import ShellEstimator
from firmware_py.estimation.fix import PositionFixFilter
from hil_bench.emulator.localizer import LocalizerModel, LocalizerSimConfig
from hil_bench.emulator.sensors import ImuModel, quat_matrix
from tests.estimation.helpers import BALL, circle


@dataclass
class FixRun:
    filt: PositionFixFilter
    t: np.ndarray
    err: np.ndarray          # (N,) |estimated - true| position [m]
    est: np.ndarray          # (N, 2) estimated position
    pos: np.ndarray          # (N, 2) true position
    outcomes: list           # (t, status, outlier) per delivered fix
    loc: LocalizerModel | None


def run_fixes(duration: float = 10.0, seed: int = 1, sim: LocalizerSimConfig | None = None,
              params: LocalizerParams | None = None, pos_err=(0.0, 0.0), R_true: float = BALL.R,
              as_if_now: bool = False, fixes: bool = True) -> FixRun:
    spec = ImuSpec()
    dt = spec.dt
    t = np.arange(0.0, duration, dt)
    quat, omega, alpha, pos = circle(t, R=R_true)
    imu = ImuModel(spec, R=R_true, g=BALL.g, seed=seed)
    filt = PositionFixFilter(ShellEstimator(spec, EncoderSpec(), BALL, dt=dt),
                             params or LocalizerParams())
    sim = replace(sim or LocalizerSimConfig(), seed=seed + 500)
    loc = LocalizerModel(sim) if fixes else None
    mount = quat_matrix(np.asarray(spec.mount_quat, float))
    err = np.empty(len(t))
    est = np.empty((len(t), 2))
    outcomes = []
    for k in range(len(t)):
        s = imu.measure(quat[k], omega[k], alpha[k])
        if k == 0:
            filt.reset(quat[0], pos[0] + np.asarray(pos_err), quat_matrix(quat[0]) @ mount @ s.gyro)
        else:
            filt.predict(dt)
        filt.update_imu(s.gyro, s.accel, float(t[k]))
        if loc is not None:
            for f in loc.step(float(t[k]), pos[k]):
                st = filt.update_fix(f.x, f.y, f.std, 0.0 if as_if_now else f.age)
                outcomes.append((float(t[k]), st, f.outlier))
        est[k] = filt.ekf.nominal[16:18]
        err[k] = np.linalg.norm(est[k] - pos[k])
    return FixRun(filt, t, err, est, pos, outcomes, loc)


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))
