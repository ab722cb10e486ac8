"""Online rolling-radius estimator (firmware_py.estimation.radius) on kinematic data.

Truth: the circle reference ``omega = (cos c t, -sin c t, 0)`` plus two angular-
acceleration sinusoids (the ball_robot floor bumps), attitude integrated with the midpoint
rate, sampled by the emulator's IMU model with the plant's radius.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from firmware_py.config.sensors import EncoderSpec, EstimatorParams, ImuSpec
from firmware_py.estimation import ShellEstimator
from firmware_py.estimation.radius import (
    ST_LOW_EXCITATION,
    ST_REJECTED,
    RollingRadiusEstimator,
    _butter2,
    _impulse_energy,
)
from firmware_py.model.params import BallParams
from firmware_py.model.rotations import quat_integrate_world
from hil_bench.emulator.sensors import ImuModel

SPEC = ImuSpec()
DT = SPEC.dt
C = math.pi / 10.0
BUMPS = ((0, 0.5, 4.4, 0.0), (1, 0.5, 8.2, 1.0))  # axis, rad/s^2, rad/s, phase


def truth(duration: float, bumps=BUMPS):
    t = np.arange(0.0, duration, DT)
    w = np.stack([np.cos(C * t), -np.sin(C * t), 0.0 * t], axis=1)
    a = C * np.stack([-np.sin(C * t), -np.cos(C * t), 0.0 * t], axis=1)
    for ax, amp, f, ph in bumps:
        w[:, ax] += amp / f * np.sin(f * t + ph)
        a[:, ax] += amp * np.cos(f * t + ph)
    q = np.empty((len(t), 4))
    q[0] = (1.0, 0.0, 0.0, 0.0)
    wm = np.empty(3)
    for k in range(1, len(t)):
        tm = t[k - 1] + 0.5 * DT
        wm[:] = (math.cos(C * tm), -math.sin(C * tm), 0.0)
        for ax, amp, f, ph in bumps:
            wm[ax] += amp / f * math.sin(f * tm + ph)
        q[k] = quat_integrate_world(q[k - 1], wm, DT)
    return t, q, w, a


_TRUTH: dict = {}


def cached_truth(duration: float, bumps=BUMPS):
    key = (duration, bumps)
    if key not in _TRUTH:
        _TRUTH[key] = truth(duration, bumps)
    return _TRUTH[key]


def make(radius0: float = 0.20, **kw) -> RollingRadiusEstimator:
    return RollingRadiusEstimator(radius0, DT, SPEC.lever_arm,
                                  gyro_noise_std=SPEC.gyro_sample_std, **kw)


def run_true_attitude(r_plant: float, r_prior: float, seed: int, duration: float = 12.0,
                      bumps=BUMPS, **kw) -> RollingRadiusEstimator:
    """The estimator fed the true attitude and the IMU model's true biases."""
    t, q, w, a = cached_truth(duration, bumps)
    imu = ImuModel(SPEC, R=r_plant, g=9.81, seed=seed)
    est = make(r_prior, **kw)
    for k in range(len(t)):
        s = imu.measure(q[k], w[k], a[k])
        est.update(s.gyro, s.accel, q[k], imu.gyro_bias, imu.accel_bias)
    return est


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_recovers_a_known_radius(seed):
    est = run_true_attitude(0.21, 0.20, seed)
    err = est.radius - 0.21
    assert abs(err) < 0.01 * 0.21            # within 1 % after 12 s
    assert est.std < 2e-3                     # and it knows it has learnt
    assert abs(err) < 3.0 * est.std
    assert est.counts["samples"] == 6000 and est.counts["rejected"] == 0


@pytest.mark.parametrize("seed", [3, 4])
def test_stays_put_when_the_prior_is_right(seed):
    est = run_true_attitude(0.20, 0.20, seed)
    assert abs(est.radius - 0.20) < 0.005 * 0.20


def test_reported_std_is_not_optimistic():
    z = []
    for seed in range(10, 16):
        est = run_true_attitude(0.21, 0.20, seed, duration=8.0)
        z.append((est.radius - 0.21) / est.std)
    rms = float(np.sqrt(np.mean(np.square(z))))
    assert 0.2 < rms < 1.5, z


def test_with_the_shell_estimator_and_feedback():
    """EKF attitude and biases in, estimate fed back as the EKF's rolling radius."""
    t, q, w, a = cached_truth(12.0)
    imu = ImuModel(SPEC, R=0.21, g=9.81, seed=7)
    ball = BallParams(m=0.5, mp=1.0, R=0.20, l=0.15, g=9.81, Jpc=0.02)
    ekf = ShellEstimator(SPEC, EncoderSpec(), ball, EstimatorParams(), dt=DT)
    est = make(0.20)
    for k in range(len(t)):
        s = imu.measure(q[k], w[k], a[k])
        if k == 0:
            ekf.reset(q[0], (0.0, 0.0), w[0])
        else:
            ekf.predict(DT)
        ekf.update_imu(s.gyro, s.accel, t[k])
        e = ekf.estimate()
        est.update(s.gyro, s.accel, e.quat, e.gyro_bias, e.accel_bias)
        ekf.rolling_radius = est.radius
    assert abs(est.radius - 0.21) < 0.01 * 0.21
    assert ekf.rolling_radius == est.radius


def test_without_excitation_it_holds_its_prior():
    """Steady circle: the in-band regressor is noise; the gate keeps the prior."""
    est = run_true_attitude(0.21, 0.20, 5, duration=10.0, bumps=())
    assert est.radius == 0.20
    assert est.std == pytest.approx(est.prior_std, rel=1e-3)
    assert est.counts["low_excitation"] > 4000


def test_ungated_it_drifts_on_the_steady_circle():
    """What the gate prevents: gyro noise in the regressor and the attitude biases it."""
    est = run_true_attitude(0.21, 0.20, 5, duration=10.0, bumps=(), max_noise_bias=1e3)
    assert est.radius < 0.195


def test_rejects_non_finite_input_without_changing_state():
    est = run_true_attitude(0.21, 0.20, 0, duration=2.0)
    before = est._st.copy()
    good = np.array([0.1, 0.0, 0.0]), np.array([0.0, 0.0, 9.81])
    q = np.array([1.0, 0.0, 0.0, 0.0])
    for gyro, accel, quat, bg in (
            ((np.nan, 0, 0), good[1], q, None), (good[0], (0, np.inf, 0), q, None),
            (good[0], good[1], (np.nan, 0, 0, 0), None), (good[0], good[1], (0, 0, 0, 0), None),
            (good[0], good[1], q, (0, 0, np.nan))):
        code = est.update(np.asarray(gyro, float), np.asarray(accel, float),
                          np.asarray(quat, float), None if bg is None else np.asarray(bg, float))
        assert code == ST_REJECTED
    np.testing.assert_array_equal(est._st, before)
    assert est.counts["rejected"] == 5


@pytest.mark.parametrize("r_plant, bound", [(0.6, 0.4), (0.02, 0.1)])
def test_output_is_clamped(r_plant, bound):
    # residual gate off: by default a gross mismatch is gated, not learnt
    est = run_true_attitude(r_plant, 0.20, 1, duration=6.0, gate=1e6, prior_std=0.5)
    assert 0.1 <= est.radius <= 0.4
    assert est.radius == pytest.approx(bound)


def test_noise_equivalent_factor_matches_scipy():
    """kappa = 1 / sum(h^2) of the band-pass, against scipy's Butterworth design."""
    fs = 1.0 / DT
    hp = _butter2(0.3, fs, highpass=True)
    lp = _butter2(2.5, fs, highpass=False)
    b_h, a_h = signal.butter(2, 0.3, "highpass", fs=fs)
    b_l, a_l = signal.butter(2, 2.5, "lowpass", fs=fs)
    np.testing.assert_allclose(hp, [*b_h, *a_h[1:]], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(lp, [*b_l, *a_l[1:]], rtol=1e-9, atol=1e-12)
    imp = np.zeros(40000)
    imp[0] = 1.0
    h = signal.lfilter(b_l, a_l, signal.lfilter(b_l, a_l, signal.lfilter(b_h, a_h, imp)))
    assert _impulse_energy([hp, lp, lp], 40000) == pytest.approx(float(h @ h), rel=1e-9)
    assert make().kappa == pytest.approx(1.0 / float(h @ h), rel=1e-6)


def test_low_excitation_status_and_reset():
    est = make(0.20)
    g = np.array([0.0, 0.0, 0.0])
    a = np.array([0.0, 0.0, 9.81])
    q = np.array([1.0, 0.0, 0.0, 0.0])
    codes = {est.update(g, a, q) for _ in range(1000)}
    assert ST_LOW_EXCITATION in codes      # at rest past the warm-up: nothing to learn
    assert est.radius == 0.20
    est.reset(0.25)
    assert est.radius == 0.25 and est.counts["samples"] == 0


@pytest.mark.parametrize("kw", [dict(radius0=-1.0), dict(dt=0.0), dict(hp_hz=3.0),
                                dict(prior_std=0.0), dict(attitude_tau_s=0.0),
                                dict(hp_order=3), dict(max_noise_bias=0.0)])
def test_bad_parameters_raise(kw):
    args = dict(radius0=0.2, dt=DT, lever_arm=SPEC.lever_arm)
    args.update(kw)
    with pytest.raises(ValueError):
        RollingRadiusEstimator(**args)
