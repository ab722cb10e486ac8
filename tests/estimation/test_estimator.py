"""ShellEstimator behaviour: convergence, gating, dropouts, bad readings, health, API."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from firmware_py.config.sensors import EncoderSpec, EstimatorParams, ImuSpec
from firmware_py.estimation import Estimate, ShellEstimator
from hil_bench.emulator.sensors import ImuModel

from .helpers import BALL, rot, wxyz

SPEC = ImuSpec()
DT = SPEC.dt
Q_TILT = wxyz(Rotation.from_rotvec([0.2, -0.1, 0.4]))


def _static(est: ShellEstimator, n: int, seed: int = 0, t0: float = 0.0) -> ImuModel:
    model = ImuModel(SPEC, BALL.R, BALL.g, seed=seed)
    for k in range(n):
        s = model.measure(Q_TILT, np.zeros(3), np.zeros(3))
        est.predict(DT)
        est.update_imu(s.gyro, s.accel, t0 + (k + 1) * DT)
    return model


def _tilt_error(q_est: np.ndarray, q_true: np.ndarray) -> float:
    up_e = rot(q_est).inv().apply([0, 0, 1.0])
    up_t = rot(q_true).inv().apply([0, 0, 1.0])
    return math.acos(min(1.0, float(up_e @ up_t)))


def _make(quat0=Q_TILT, **kw) -> ShellEstimator:
    return ShellEstimator(SPEC, EncoderSpec(), BALL, EstimatorParams(**kw), dt=DT, quat0=quat0)


def test_static_tilt_converges_from_a_wrong_start() -> None:
    est = _make(quat0=(1.0, 0.0, 0.0, 0.0), initial_tilt_std=0.3)
    assert _tilt_error(est.estimate().quat, Q_TILT) > 0.2
    model = _static(est, 1500)
    e = est.estimate()
    assert isinstance(e, Estimate) and e.health.ok
    assert _tilt_error(e.quat, Q_TILT) < 3 * e.tilt_std + 2e-3
    # the gyro bias is learnt (sensor frame) except along gravity, which at rest looks
    # exactly like a yaw rate and stays unobservable
    up = rot(Q_TILT).inv().apply([0.0, 0.0, 1.0])
    err = e.gyro_bias - model.gyro_bias
    assert np.linalg.norm(err - (err @ up) * up) < 1e-3
    assert e.health.yaw_drift is False
    assert e.health.rejected_gate_accel + e.health.rejected_gate_gyro <= 3


def test_outlier_is_gated_and_counted() -> None:
    est = _make()
    _static(est, 500)
    before = est.estimate()
    est.predict(DT)
    bump = np.array([0.0, 0.0, 0.0]), np.array([15.0, -8.0, 30.0])  # a knock, not a rotation
    assert est.update_imu(*bump, t=10.0)  # the gyro half is still accepted
    after = est.estimate()
    assert after.health.rejected_gate_accel == before.health.rejected_gate_accel + 1
    assert _tilt_error(after.quat, before.quat) < 1e-3


def test_nonfinite_and_saturated_readings_are_rejected_without_touching_the_state() -> None:
    est = _make()
    _static(est, 200)
    est.predict(DT)
    x = est.ekf.nominal.copy()
    assert not est.update_imu([np.nan, 0, 0], [0, 0, 9.8], t=5.0)
    assert not est.update_imu([0, 0, 0], [0, np.inf, 9.8], t=5.1)
    assert not est.update_imu([0, 0], [0, 0, 9.8], t=5.2)
    np.testing.assert_array_equal(est.ekf.nominal, x)
    h = est.health()
    assert h.rejected_nonfinite == 3
    gyro_sat = np.array([SPEC.gyro_range, 0.0, 0.0])
    assert est.update_imu(gyro_sat, rot(Q_TILT).inv().apply([0, 0, 9.8]), t=5.3)  # accel used
    assert est.health().rejected_saturated == 1
    assert est.health().rejected_gate_gyro == 0  # saturation is not an innovation test


def test_stale_and_out_of_order_frames() -> None:
    est = _make()
    _static(est, 10)
    n = est.health().imu_frames
    assert not est.update_imu([0, 0, 0], [0, 0, 9.8], t=0.0)  # older than the last frame
    assert est.health().imu_frames == n


def test_dropout_grows_covariance_then_faults_and_reset_clears_it() -> None:
    est = _make(max_tilt_std=0.05)
    _static(est, 500)
    P0 = est.estimate().cov.copy()
    for _ in range(20):
        est.predict(DT)
    e = est.estimate()
    assert e.health.imu_stale and e.health.missed_periods >= 19
    assert np.all(np.diag(e.cov)[:9] > np.diag(P0)[:9])
    assert e.health.ok
    for _ in range(2000):
        est.predict(DT)
        if not est.health().ok:
            break
    h = est.health()
    assert h.fault_reason == "estimator_covariance"
    _static(est, 5, t0=100.0)
    assert est.health().fault_reason == "estimator_covariance"  # latched
    est.reset(Q_TILT)
    assert est.health().ok and est.health().imu_frames == 0


def test_gyro_gating_run_faults() -> None:
    est = _make(gate_fault_count=5)
    _static(est, 300)
    accel = rot(Q_TILT).inv().apply([0, 0, 9.8])
    for k in range(5):
        est.predict(DT)
        est.update_imu([20.0, -20.0, 20.0], accel, t=50.0 + k * DT)
    assert est.health().rejected_gate_gyro == 5
    assert est.health().fault_reason == "estimator_gating"


def test_yaw_drift_flag_without_magnetometer_and_magnetometer_bounds_yaw() -> None:
    est = _make(max_yaw_std=0.051)
    for _ in range(2000):
        est.predict(DT)
        est.update_imu(*_level_reading(), t=est.t)
    assert est.estimate().health.yaw_drift
    mag_spec = ImuSpec(magnetometer=True)
    start = wxyz(Rotation.from_rotvec([0.0, 0.0, 0.04]) * rot(Q_TILT))  # 1 sigma of yaw off
    est_m = ShellEstimator(mag_spec, EncoderSpec(), BALL, EstimatorParams(), dt=DT,
                           quat0=start)
    model = ImuModel(mag_spec, BALL.R, BALL.g, seed=2)
    for _ in range(500):
        s = model.measure(Q_TILT, np.zeros(3), np.zeros(3))
        est_m.predict(DT)
        est_m.update_imu(s.gyro, s.accel, est_m.t, mag=s.mag)
    e = est_m.estimate()
    assert e.yaw_std < 0.02 and not e.health.yaw_drift
    err = rot(e.quat) * rot(Q_TILT).inv()
    yaw_err = abs(err.as_rotvec()[2])
    assert yaw_err < 3 * e.yaw_std and yaw_err < 0.04  # started 0.04 off
    assert e.health.rejected_gate_mag <= 2


def _level_reading() -> tuple[np.ndarray, np.ndarray]:
    return np.zeros(3), np.array([0.0, 0.0, BALL.g])


def test_encoders_pass_through_and_bad_frames_are_rejected() -> None:
    est = _make()
    assert est.update_encoders([0.1, -0.2], [1.0, 2.0], t=0.1)
    assert not est.update_encoders([np.nan, 0.0], [0.0, 0.0], t=0.2)
    assert not est.update_encoders([0.0, 0.0], [99.0, 0.0], t=0.3)  # beyond rate_range
    e = est.estimate()
    np.testing.assert_allclose(e.q, [0.1, -0.2])
    np.testing.assert_allclose(e.dq, [1.0, 2.0])
    assert e.health.rejected_encoders == 2
    for _ in range(20):
        est.predict(DT)
    assert est.health().encoders_stale


def test_estimate_outputs_are_consistent() -> None:
    est = _make()
    _static(est, 50)
    e = est.estimate()
    assert e.cov.shape == (17, 17) and np.allclose(e.cov, e.cov.T)
    assert np.all(np.linalg.eigvalsh(e.cov) > 0)
    np.testing.assert_allclose(e.chart[:2], e.position)
    assert e.chart_margin == pytest.approx(math.cos(e.chart[3]))
    e.quat[0] = 7.0  # a snapshot: changing it does not change the filter
    assert est.estimate().quat[0] != 7.0


def test_generic_filterpy_update_takes_a_position_fix() -> None:
    est = _make(initial_position_std=1.0)
    est.predict(DT)

    def H(_x):
        out = np.zeros((2, 17))
        out[0, 15] = out[1, 16] = 1.0
        return out

    est.ekf.update(np.array([0.3, -0.4]), H, lambda x: x[16:18], R=1e-4)
    e = est.estimate()
    np.testing.assert_allclose(e.position, [0.3, -0.4], atol=1e-3)
    assert e.cov[15, 15] < 2e-4
    est.predict(DT)  # the compiled updates still work after the generic one
    assert est.update_imu(np.zeros(3), rot(Q_TILT).inv().apply([0, 0, BALL.g]), t=1.0)
    with pytest.raises(NotImplementedError):
        est.ekf.predict_update(None)


@pytest.mark.parametrize("kwargs", [{"dt": 0.0}, {"dt": math.nan}, {"quat0": (0, 0, 0, 0)},
                                    {"position0": (1.0,)}, {"omega0": (0, 0, math.inf)}])
def test_bad_arguments_raise_value_error(kwargs) -> None:
    with pytest.raises(ValueError):
        ShellEstimator(SPEC, EncoderSpec(), BALL, **kwargs)
    with pytest.raises(ValueError):
        _make().predict(-1.0)


def test_zero_dt_predict_is_a_no_op() -> None:
    est = _make()
    x, P = est.ekf.nominal.copy(), est.ekf.P.copy()
    est.predict(0.0)
    np.testing.assert_array_equal(est.ekf.nominal, x)
    np.testing.assert_array_equal(est.ekf.P, P)
    assert est.t == 0.0


def test_measured_state_is_the_snapshots_law_input_bit_for_bit() -> None:
    # the controller's per-period call: the same numbers as estimate(), no snapshot built
    est = _make()
    model = _static(est, 50)
    est.update_encoders([0.1, -0.2], [1.0, 2.0], t=1.0)
    for k in range(5):
        s = model.measure(Q_TILT, np.array([0.3, -0.2, 0.1]), np.array([0.5, 0.0, -0.4]))
        est.predict(DT)
        est.update_imu(s.gyro, s.accel, 2.0 + k * DT)
    out = np.full(12, np.nan)
    assert est.measured_state(out) is None
    e = est.estimate()
    expected = np.concatenate((e.chart, e.omega, e.q, e.dq))
    assert out.tobytes() == expected.tobytes()
    # a latched fault: its reason, and the buffer is left as it was
    for _ in range(5000):
        est.predict(DT)
        if est.fault_reason is not None:
            break
    before = out.copy()
    assert est.measured_state(out) == est.health().fault_reason == "estimator_covariance"
    assert out.tobytes() == before.tobytes()


def test_pass_through_measured_state_matches_its_estimate() -> None:
    from firmware_py.runtime.passthrough import PassThroughEstimator

    est = PassThroughEstimator(BALL.R, quat0=Q_TILT)
    est.predict(DT)
    est.update_imu(np.array([0.1, -0.2, 0.05]), np.array([0.0, 0.0, BALL.g]), DT)
    est.update_encoders(np.array([0.1, 0.2]), np.array([-0.3, 0.4]), DT)
    out = np.zeros(12)
    assert est.measured_state(out) is None
    e = est.estimate()
    assert out.tobytes() == np.concatenate((e.chart, e.omega, e.q, e.dq)).tobytes()
