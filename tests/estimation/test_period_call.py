"""``ShellEstimator.predict_update_imu`` (one compiled call per period) against
``predict`` then ``update_imu``: the same state, covariance, counters and faults."""

from __future__ import annotations

import math

import numpy as np
import pytest

from firmware_py.config.sensors import EncoderSpec, EstimatorParams, ImuSpec
from firmware_py.estimation import ShellEstimator
from hil_bench.emulator.sensors import ImuModel

from .helpers import BALL

SPEC = ImuSpec()
DT = SPEC.dt


def _pair(**kw) -> tuple[ShellEstimator, ShellEstimator]:
    make = lambda: ShellEstimator(SPEC, EncoderSpec(), BALL, EstimatorParams(**kw), dt=DT,  # noqa: E731
                                  quat0=(0.98, 0.1, -0.15, 0.05))
    return make(), make()


def _same(a: ShellEstimator, b: ShellEstimator) -> None:
    np.testing.assert_allclose(a.ekf.nominal, b.ekf.nominal, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(a.ekf.P, b.ekf.P, rtol=1e-12, atol=1e-18)
    assert a.counts == b.counts
    assert a.fault_reason == b.fault_reason
    assert (a.t, a._since_imu, a._last_imu_t) == pytest.approx((b.t, b._since_imu, b._last_imu_t))


def _readings(n: int) -> list[tuple[np.ndarray, np.ndarray]]:
    model = ImuModel(SPEC, BALL.R, BALL.g, seed=3)
    out = []
    for k in range(n):
        w = np.array([0.3 * math.sin(0.01 * k), 0.2, -0.1])
        s = model.measure(np.array([0.98, 0.1, -0.15, 0.05]) / 1.0, w, np.zeros(3))
        out.append((np.array(s.gyro, float), np.array(s.accel, float)))
    return out


def test_period_call_equals_predict_then_update() -> None:
    a, b = _pair()
    r = _readings(400)
    results = []
    for k, (g, acc) in enumerate(r):
        t = (k + 1) * DT
        if k == 100:
            g = g + 5.0                          # an outlier: gated
        if k == 150:
            acc = acc.copy()
            acc[1] = math.nan                    # non-finite: rejected
        if k == 200:
            g = np.full(3, SPEC.gyro_range)      # saturated gyro
        if k == 250:
            t = 0.5 * DT                         # not newer than the last frame: dropped
        if k == 300:
            g = [0.0, 0.0]                       # not a 3-vector
        dt = 0.0 if k == 350 else DT             # two ticks at one time: no propagation
        got = a.predict_update_imu(dt, g, acc, t)
        b.predict(dt)
        want = b.update_imu(g, acc, t)
        assert got == want, k
        results.append(got)
        _same(a, b)
    assert a.counts["rejected_gate_gyro"] >= 1 and a.counts["rejected_nonfinite"] >= 2
    assert a.counts["rejected_saturated"] >= 1 and results.count(True) > 300
    with pytest.raises(ValueError):
        a.predict_update_imu(-DT, r[0][0], r[0][1], 1.0)


def test_period_call_raises_the_covariance_fault_as_predict_does() -> None:
    # no IMU for long (stale) with tight bounds: the health check inside the call faults
    a, b = _pair(max_omega_std=1e-3, stale_imu_s=0.01)
    g, acc = _readings(1)[0]
    for _ in range(200):
        a.predict_update_imu(DT, g, acc, -1.0)    # frames too old: never fused
        b.predict(DT)
        b.update_imu(g, acc, -1.0)
    _same(a, b)
    assert a.fault_reason == "estimator_covariance"
