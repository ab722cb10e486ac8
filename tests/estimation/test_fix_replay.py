"""The compiled re-filtering of a delayed fix (``fix_replay.replay_kernel``) against the
Python loop it replaces (``PositionFixFilter(replay="python")``): the same inputs into
both, the same outcomes, the same state to a tolerance of reordered float arithmetic."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from firmware_py.config.localizer import LocalizerParams
from firmware_py.config.sensors import EncoderSpec, ImuSpec
from firmware_py.estimation import ShellEstimator
from firmware_py.estimation.fix import PositionFixFilter
from hil_bench.emulator.localizer import LocalizerModel, LocalizerSimConfig
from hil_bench.emulator.sensors import ImuModel, quat_matrix
from tests.estimation.helpers import BALL, circle

# a 1-ulp difference (a sum in another order) stays within these through the filter
RTOL, ATOL = 1e-9, 1e-12


def _pair(params: LocalizerParams, spec: ImuSpec) -> list[PositionFixFilter]:
    return [PositionFixFilter(ShellEstimator(spec, EncoderSpec(), BALL, dt=spec.dt), params,
                              replay=mode) for mode in ("compiled", "python")]


def _assert_same(a: PositionFixFilter, b: PositionFixFilter) -> None:
    np.testing.assert_allclose(a.ekf.nominal, b.ekf.nominal, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(a.ekf.P, b.ekf.P, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(a._c, b._c, rtol=RTOL, atol=ATOL)
    assert a._s == pytest.approx(b._s, rel=RTOL, abs=ATOL)
    assert a._sig == pytest.approx(b._sig, rel=RTOL, abs=ATOL)
    assert a.ekf.R_shell == pytest.approx(b.ekf.R_shell, rel=RTOL)
    h, g = a._h, b._h
    assert (h.n, h.head) == (g.n, g.head)
    used = [h.slot(k) for k in range(h.n - 1)]       # the live slot is not saved yet
    np.testing.assert_allclose(h.nom[used], g.nom[used], rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(h.P[used], g.P[used], rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(h.aug[used], g.aug[used], rtol=RTOL, atol=ATOL)


def _same_status(a: PositionFixFilter, b: PositionFixFilter) -> None:
    sa, sb = dataclasses.asdict(a.fix_status()), dataclasses.asdict(b.fix_status())
    for key, va in sa.items():
        if isinstance(va, float):
            assert va == pytest.approx(sb[key], rel=RTOL, abs=ATOL), key
        else:
            assert va == pytest.approx(sb[key], rel=RTOL, abs=ATOL) if key.startswith(
                "alignment") else va == sb[key], key


def _drive(params: LocalizerParams, duration: float, seed: int, magnetometer: bool = False,
           pos_err=(0.0, 0.0)) -> tuple[list[PositionFixFilter], list[str]]:
    """Both filters on the kinematic circle with a localizer that drops, delays, jitters
    (out-of-order captures) and sends outliers, plus fixes too old, invalid, and two at
    one capture time. Checks the state after every fix; returns the filters and the
    outcomes."""
    spec = ImuSpec(magnetometer=magnetometer)
    dt = spec.dt
    t = np.arange(0.0, duration, dt)
    quat, omega, alpha, pos = circle(t, R=0.21)
    imu = ImuModel(spec, R=0.21, g=BALL.g, seed=seed)
    sim = LocalizerSimConfig(rate_hz=80.0, latency_s=0.06, latency_jitter_s=0.03,
                             noise_std_m=0.005, dropout_fraction=0.1, outlier_fraction=0.05,
                             outlier_m=0.5, seed=seed + 7)
    loc = LocalizerModel(sim)
    filters = _pair(params, spec)
    mount = quat_matrix(np.asarray(spec.mount_quat, float))
    outcomes: list[str] = []
    rng = np.random.default_rng(seed)
    for k in range(len(t)):
        s = imu.measure(quat[k], omega[k], alpha[k])
        fixes = [(f.x, f.y, f.std, f.age) for f in loc.step(float(t[k]), pos[k])]
        if k % 97 == 50:      # too old, invalid, a pair at one capture time, a late one
            p = pos[k - 20]
            fixes += [(p[0], p[1], 0.005, 0.4), (math.nan, 0.0, 0.005, 0.01),
                      (p[0] + 0.003, p[1], 0.005, 20 * dt), (p[0], p[1] - 0.002, 0.004, 20 * dt),
                      (pos[k - 90][0], pos[k - 90][1], 0.005, 90 * dt)]
        rng.shuffle(fixes)
        for f in filters:
            if k == 0:
                f.reset(quat[0], pos[0] + np.asarray(pos_err),
                        quat_matrix(quat[0]) @ mount @ s.gyro)
            else:
                f.predict(dt)
            f.update_imu(s.gyro, s.accel, float(t[k]), s.mag if magnetometer else None)
        for x, y, std, age in fixes:
            got = [f.update_fix(x, y, std, age) for f in filters]
            assert got[0] == got[1]
            outcomes.append(got[0])
            _assert_same(*filters)
    _assert_same(*filters)
    _same_status(*filters)
    return filters, outcomes


@pytest.mark.parametrize("radius_state", [False, True])
def test_compiled_replay_equals_the_python_loop(radius_state: bool) -> None:
    _, outcomes = _drive(LocalizerParams(radius_state=radius_state), 3.0, seed=11)
    for what in ("accepted", "rejected_gate", "late", "invalid"):
        assert what in outcomes, what


def test_compiled_replay_equals_the_python_loop_through_an_acquisition() -> None:
    # 0.3 m off: the first fix opens the covariance (every stored posterior too)
    filters, _ = _drive(LocalizerParams(radius_state=True), 1.5, seed=12, pos_err=(0.3, 0.0))
    assert filters[0].fix_status().reacquired >= 1


def test_compiled_replay_equals_the_python_loop_with_a_magnetometer() -> None:
    _drive(LocalizerParams(), 1.0, seed=13, magnetometer=True)


def test_imu_frames_beyond_the_first_of_a_period_are_replayed() -> None:
    spec = ImuSpec()
    filters = _pair(LocalizerParams(radius_state=True), spec)
    rng = np.random.default_rng(3)
    for k in range(60):
        for f in filters:
            f.predict()
        for i in range(3):       # three frames in one period: the ring's capacity grows
            g, a = rng.normal(0.0, 0.05, 3), np.array([0.0, 0.0, 9.81]) + rng.normal(0, 0.05, 3)
            for f in filters:
                f.update_imu(g, a, k * spec.dt + i * 1e-4)
    assert filters[0]._h.imu.shape[1] >= 3
    for f in filters:
        assert f.update_fix(0.002, -0.001, 0.005, 0.05) == "accepted"
    _assert_same(*filters)


def test_two_fixes_at_one_period_each_count_once() -> None:
    # at rest, two fixes of variance r at the live period: the position information is
    # 1/p0 + 2/r, whichever came first (the second fix's re-run must not apply the first
    # one again)
    spec = ImuSpec()
    for mode in ("compiled", "python"):
        f = PositionFixFilter(ShellEstimator(spec, EncoderSpec(), BALL, dt=spec.dt),
                              LocalizerParams(), replay=mode)
        for k in range(10):
            f.predict()
            f.update_imu(np.zeros(3), np.array([0.0, 0.0, 9.81]), k * spec.dt)
        p0 = f.ekf.P[15, 15]
        r = 0.004**2
        assert f.update_fix(0.0, 0.0, 0.004, 0.0) == "accepted"
        assert f.update_fix(0.0, 0.0, 0.004, 0.0) == "accepted"
        assert 1.0 / f.ekf.P[15, 15] == pytest.approx(1.0 / p0 + 2.0 / r, rel=1e-3)
        # and two at an older period, re-run to the present: the same information
        g = PositionFixFilter(ShellEstimator(spec, EncoderSpec(), BALL, dt=spec.dt),
                              LocalizerParams(), replay=mode)
        for k in range(10):
            g.predict()
            g.update_imu(np.zeros(3), np.array([0.0, 0.0, 9.81]), k * spec.dt)
        for _ in range(2):
            assert g.update_fix(0.0, 0.0, 0.004, 5 * spec.dt) == "accepted"
        assert 1.0 / g.ekf.P[15, 15] == pytest.approx(1.0 / p0 + 2.0 / r, rel=2e-2)


def test_replay_mode_validated() -> None:
    spec = ImuSpec()
    with pytest.raises(ValueError, match="replay"):
        PositionFixFilter(ShellEstimator(spec, EncoderSpec(), BALL, dt=spec.dt),
                          LocalizerParams(), replay="fast")


def test_exercise_kernels_runs_the_replay_whatever_the_alignment() -> None:
    from firmware_py.estimation.fix_replay import replay_kernel

    spec = ImuSpec()
    f = PositionFixFilter(ShellEstimator(spec, EncoderSpec(), BALL, dt=spec.dt),
                          LocalizerParams(alignment="estimate", origin=(1.0, 2.0)))
    f.exercise_kernels()
    assert f.fix_status().accepted == 1
    assert replay_kernel.signatures


def test_compiled_replay_equals_the_python_loop_across_a_gyro_reacquisition() -> None:
    # the slip transient of test_reacquire: the live gyro is re-acquired, and fixes 40 ms
    # old re-run those periods (the frame's flag re-acquires again in both loops)
    from tests.estimation.test_reacquire import slip_imu

    spec = ImuSpec()
    filters = _pair(LocalizerParams(radius_state=True), spec)
    for k, (quat, _, gyro, accel) in enumerate(slip_imu(0.4)):
        for f in filters:
            if k == 0:
                f.reset(quat, (0.0, 0.0), (0.0, 0.0, 0.0))
            else:
                f.predict()
            f.update_imu(gyro, accel, k * spec.dt)
        if k % 10 == 5:
            got = [f.update_fix(0.0, 0.0, 0.005, 0.04) for f in filters]
            assert got[0] == got[1]
            _assert_same(*filters)
    assert all(f.base.counts["gyro_reacquired"] >= 1 for f in filters)
    _same_status(*filters)
