"""The gyro's re-acquisition after a run of gated frames (firmware_py.estimation.reacquire):
a slip transient does not fault the estimator, a faulty gyro still does."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from firmware_py.config.sensors import EncoderSpec, EstimatorParams, ImuSpec
from firmware_py.estimation import ShellEstimator
from hil_bench.emulator.sensors import ImuModel, quat_matrix

from .helpers import BALL, wxyz

SPEC = ImuSpec()
DT = SPEC.dt


def slip_imu(duration: float, alpha_slip: float = 40.0, t_slip: float = 0.04,
             gyro_offset: np.ndarray | None = None, seed: int = 2):
    """IMU samples ``(true quat, true world rate, gyro, accel)``: at rest until 0.2 s,
    then the shell spins up about x at ``alpha_slip`` [rad/s^2] for ``t_slip`` s while
    its centre stays put (it slips: the contact lets go), then rolls on at the rate
    reached. ``gyro_offset``: added to the gyro from 0.2 s on (a sensor fault instead).
    One per period."""
    imu = ImuModel(SPEC, R=BALL.R, g=BALL.g, seed=seed)
    theta, w = 0.0, 0.0
    for k in range(int(duration / DT)):
        t = k * DT
        a = alpha_slip if 0.2 <= t < 0.2 + t_slip else 0.0
        quat = wxyz(Rotation.from_rotvec([theta, 0.0, 0.0]))
        # the centre: still while slipping, rolling at a constant rate after
        omega = np.array([w, 0.0, 0.0])
        s = imu.measure(quat, omega, np.array([a, 0.0, 0.0]), np.zeros(3))
        gyro = s.gyro if gyro_offset is None or t < 0.2 else s.gyro + gyro_offset
        yield quat, omega, gyro, s.accel
        theta += w * DT + 0.5 * a * DT * DT
        w += a * DT


def _slip_run(est_params: EstimatorParams, duration: float = 0.6, **kw):
    """The estimator through :func:`slip_imu`; returns it and the body-rate error at the
    end (the world rate also carries the yaw error the transient left, unobservable
    here)."""
    est = ShellEstimator(SPEC, EncoderSpec(), BALL, est_params, dt=DT)
    mount = quat_matrix(np.asarray(SPEC.mount_quat, float))
    last = None
    for k, sample in enumerate(slip_imu(duration, **kw)):
        quat, _, gyro, accel = last = sample
        if k == 0:
            est.reset(quat, (0.0, 0.0), quat_matrix(quat) @ mount @ gyro)
        else:
            est.predict(DT)
        est.update_imu(gyro, accel, k * DT)
    w_body = quat_matrix(last[0]).T @ last[1]       # the truth at the last sample
    return est, float(np.linalg.norm(est.ekf.nominal[4:7] - w_body))


def test_a_slip_transient_locked_the_gyro_out_without_reacquisition() -> None:
    est, err = _slip_run(EstimatorParams(gyro_reacquire_after=0))
    assert est.health().fault_reason == "estimator_gating"
    assert err > 0.1           # the rate lost


def test_a_slip_transient_is_reacquired_not_a_fault() -> None:
    est, err = _slip_run(EstimatorParams())
    h = est.health()
    assert h.ok, h.fault_reason
    assert h.gyro_reacquired >= 1
    assert err < 0.01          # the rate is tracked again after the transient


def test_a_faulty_gyro_still_faults() -> None:
    # a gyro 4 rad/s off on one axis from 0.2 s on, nothing else changing: beyond what
    # the re-acquisition opens (sqrt(gate) * 0.5 rad/s = 2.3 rad/s), the run faults
    est, _ = _slip_run(EstimatorParams(), alpha_slip=0.0, gyro_offset=np.array([0.0, 4.0, 0.0]))
    h = est.health()
    assert h.fault_reason == "estimator_gating"
    assert h.gyro_reacquired == 0


def test_reacquire_after_validated() -> None:
    import pytest

    from firmware_py.config.typed import ConfigError

    with pytest.raises(ConfigError, match="gyro_reacquire_after"):
        EstimatorParams(gyro_reacquire_after=-1)
    with pytest.raises(ConfigError, match="reacquire_omega_std"):
        EstimatorParams(reacquire_omega_std=0.0)
