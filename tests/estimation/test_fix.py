"""Position fixes as delayed measurements (firmware_py.estimation.fix) on the kinematic
circle with the emulator's IMU and localizer models."""

from __future__ import annotations

import math

import numpy as np
import pytest

from firmware_py.config.localizer import LocalizerParams
from firmware_py.config.sensors import EncoderSpec, ImuSpec
from firmware_py.config.typed import ConfigError
from firmware_py.estimation import ShellEstimator
from firmware_py.estimation.fix import PositionFixFilter, procrustes_2d
from hil_bench.emulator.localizer import LocalizerModel, LocalizerSimConfig
from tests.estimation.fix_sim import rms, run_fixes
from tests.estimation.helpers import BALL

SIM = LocalizerSimConfig(rate_hz=50.0, latency_s=0.04, noise_std_m=0.005)


def test_initial_error_of_30_cm_corrected_within_3_s() -> None:
    r = run_fixes(6.0, seed=3, sim=SIM, pos_err=(0.3, -0.05))
    assert r.err[0] > 0.29
    assert r.err[r.t >= 3.0].max() <= 0.02
    st = r.filt.fix_status()
    assert st.reacquired >= 1 and st.accepted > 250 and not st.degraded


def test_without_fixes_the_initial_error_stays() -> None:
    r = run_fixes(3.0, seed=3, pos_err=(0.3, 0.0), fixes=False)
    assert r.err[-1] > 0.25
    assert r.filt.fix_status().degraded


def test_outliers_rejected_counted_and_no_jump() -> None:
    sim = LocalizerSimConfig(rate_hz=100.0, latency_s=0.04, noise_std_m=0.005,
                             outlier_fraction=0.01, outlier_m=0.5)
    r = run_fixes(8.0, seed=5, sim=sim)
    outliers = [o for o in r.outcomes if o[2]]
    assert len(outliers) >= 3
    assert all(o[1] == "rejected_gate" for o in outliers)
    st = r.filt.fix_status()
    assert st.rejected_gate == len(outliers) and st.reacquired == 0
    # no jump: after the first fixes' convergence the estimate's step per period stays that
    # of the motion (0.2 m/s * 2 ms) plus a fraction of the noise
    steps = np.linalg.norm(np.diff(r.est, axis=0), axis=1)[r.t[1:] > 0.5]
    assert steps.max() < 0.0015
    assert r.err[r.t > 1.0].max() < 0.01


def test_latency_handled_by_refiltering_and_as_if_now_is_worse() -> None:
    base = run_fixes(6.0, seed=7, sim=LocalizerSimConfig(latency_s=0.0))
    late = run_fixes(6.0, seed=7, sim=LocalizerSimConfig(latency_s=0.08))
    now = run_fixes(6.0, seed=7, sim=LocalizerSimConfig(latency_s=0.08), as_if_now=True)
    tail = base.t > 1.0
    e0, e80, enow = rms(base.err[tail]), rms(late.err[tail]), rms(now.err[tail])
    assert e80 <= 1.2 * e0 + 5e-4
    assert enow > 3.0 * e80       # the robot rolls ~8 cm in 80 ms


def test_radius_scale_state_made_observable_by_fixes() -> None:
    with_state = run_fixes(8.0, seed=2, sim=SIM, R_true=0.21,
                           params=LocalizerParams(radius_state=True))
    st = with_state.filt.fix_status()
    assert abs(st.radius_scale - 1.05) < 0.005
    assert st.radius_scale_std < 0.005 and abs(st.radius_scale - 1.05) < 4 * st.radius_scale_std
    assert with_state.filt.rolling_radius == pytest.approx(0.2 * st.radius_scale)
    without = run_fixes(8.0, seed=2, sim=SIM, R_true=0.21)
    tail = with_state.t > 4.0
    assert rms(with_state.err[tail]) < 0.5 * rms(without.err[tail])


def test_estimated_alignment_recovers_the_localizer_frame() -> None:
    sim = LocalizerSimConfig(origin=(1.5, -0.7), heading=0.6, latency_s=0.04)
    r = run_fixes(6.0, seed=4, sim=sim,
                  params=LocalizerParams(alignment="estimate", align_fixes=40,
                                         align_min_span_m=0.1))
    st = r.filt.fix_status()
    assert st.aligned and st.aligning >= 40
    assert abs(st.alignment_heading - 0.6) < 0.05
    assert np.allclose(st.alignment_origin, (1.5, -0.7), atol=0.03)
    assert r.err[-500:].max() < 0.02


def test_configured_alignment() -> None:
    sim = LocalizerSimConfig(origin=(-2.0, 3.0), heading=-1.2)
    r = run_fixes(3.0, seed=4, sim=sim, pos_err=(0.2, 0.0),
                  params=LocalizerParams(origin=(-2.0, 3.0), heading=-1.2))
    assert r.err[r.t > 1.5].max() < 0.02
    wrong = run_fixes(3.0, seed=4, sim=sim)         # frame offset not configured
    assert wrong.filt.fix_status().rejected_gate > 50


def test_procrustes_exact() -> None:
    rng = np.random.default_rng(0)
    p = rng.normal(size=(20, 2))
    phi, o = 2.5, np.array([0.3, -4.0])
    z = o + p @ np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]]).T
    o_hat, phi_hat = procrustes_2d(p, z)
    assert phi_hat == pytest.approx(phi) and np.allclose(o_hat, o)


def test_degraded_when_fixes_stop_recovers_when_they_return_fault_only_if_configured() -> None:
    sim = LocalizerSimConfig(stop_s=2.0, resume_s=3.5)
    r = run_fixes(5.0, seed=6, sim=sim, params=LocalizerParams(degraded_after_s=0.5))
    assert not r.filt.fix_status().degraded and r.filt.health().ok
    # the same run stopped inside the outage
    mid = run_fixes(3.0, seed=6, sim=sim, params=LocalizerParams(degraded_after_s=0.5))
    st = mid.filt.fix_status()
    assert st.degraded and 0.9 < st.since_fix_s < 1.1 and mid.filt.health().ok
    faulted = run_fixes(3.0, seed=6, sim=sim,
                        params=LocalizerParams(degraded_after_s=0.5, fault_after_s=0.8))
    assert faulted.filt.health().fault_reason == "localizer_stale"


def test_late_invalid_and_future_fixes_counted() -> None:
    spec = ImuSpec()
    f = PositionFixFilter(ShellEstimator(spec, EncoderSpec(), BALL, dt=spec.dt),
                          LocalizerParams(max_age_s=0.1))
    for _ in range(100):
        f.predict()
    assert f.update_fix(0.0, 0.0, 0.005, 0.15) == "late"
    assert f.update_fix(math.nan, 0.0, 0.005, 0.0) == "invalid"
    assert f.update_fix(0.0, 0.0, -1.0, 0.0) == "invalid"
    assert f.update_fix(0.0, 0.0, 0.005, -0.01) == "invalid"
    assert f.update_fix(0.001, 0.0, 0.005, 0.05) == "accepted"
    st = f.fix_status()
    assert (st.late, st.invalid, st.accepted) == (1, 3, 1)


def test_no_fixes_is_bit_identical_to_the_plain_estimator() -> None:
    spec = ImuSpec()
    plain = ShellEstimator(spec, EncoderSpec(), BALL, dt=spec.dt)
    wrapped = PositionFixFilter(ShellEstimator(spec, EncoderSpec(), BALL, dt=spec.dt),
                                LocalizerParams())
    rng = np.random.default_rng(1)
    for k in range(300):
        g, a = rng.normal(0, 0.5, 3), np.array([0, 0, 9.81]) + rng.normal(0, 0.1, 3)
        for e in (plain, wrapped):
            e.predict()
            e.update_imu(g, a, k * spec.dt)
    assert np.array_equal(plain.ekf.nominal, wrapped.ekf.nominal)
    assert np.array_equal(plain.ekf.P, wrapped.ekf.P)


def test_config_validation() -> None:
    with pytest.raises(ConfigError, match="max_age_s"):
        LocalizerParams(max_age_s=0.0)
    with pytest.raises(ConfigError, match="fault_after_s"):
        LocalizerParams(degraded_after_s=1.0, fault_after_s=0.5)
    with pytest.raises(ConfigError, match="rate_hz"):
        LocalizerSimConfig(rate_hz=0.0)
    with pytest.raises(ConfigError, match="resume_s"):
        LocalizerSimConfig(resume_s=1.0)


def test_localizer_model_rate_latency_dropouts() -> None:
    loc = LocalizerModel(LocalizerSimConfig(rate_hz=50.0, latency_s=0.04, noise_std_m=0.0,
                                            dropout_fraction=0.2, origin=(1.0, 0.0),
                                            heading=math.pi / 2, seed=3))
    out = []
    for k in range(5000):
        out += loc.step(k * 0.002, np.array([0.5, 0.0]))
    assert loc.captured == 500 and 60 < loc.dropped < 140
    # the last two captures (9.96 s, 9.98 s) are still in flight at 9.998 s
    assert loc.captured - loc.dropped - 2 <= len(out) <= loc.captured - loc.dropped
    assert all(abs(f.age - 0.04) < 1e-9 for f in out)
    assert all(abs(f.x - 1.0) < 1e-12 and abs(f.y - 0.5) < 1e-12 for f in out)
