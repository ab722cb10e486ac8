"""The ball robot law's compiled control period (control.ball_robot_period) against the
calls it replaces."""

from __future__ import annotations

import numpy as np
import pytest

from firmware_py.control.ball_robot import BALL_ROBOT_DIAG
from firmware_py.control.ball_robot_period import (
    STAGE_LAW,
    STAGE_LIMITED,
    STAGE_MEASURED,
    ball_robot_period,
)
from firmware_py.runtime.core import ControllerCore
from firmware_py.runtime.limits import TorqueLimiter
from hil_bench.hil.setup import scenario_with


@pytest.fixture(scope="module")
def core() -> ControllerCore:
    core = ControllerCore(scenario_with({}).controller)
    est = core.estimator
    # a tilted, turning shell and swinging pendulums: every term of the law in play
    for k in range(1, 40):
        est.predict_update_imu(core.dt, np.array([0.3, -0.2, 0.1]),
                               np.array([0.4, 0.2, 9.7]), k * core.dt)
        est.update_encoders(np.array([0.05, -0.03]), np.array([0.4, -0.2]), k * core.dt)
    return core


def _period(core: ControllerCore, law, z, prev, t=0.05, nominal=None):
    est = core.estimator
    meas = np.zeros(12)
    out = (np.empty(2), np.empty(law.n_state), np.empty(len(BALL_ROBOT_DIAG)), np.empty(2))
    stage = ball_robot_period(est.ekf.nominal if nominal is None else nominal, est.q, est.dq,
                              meas, t, z, law.pv, law.gv, law.bkind, law.border, law.nb_fixed,
                              law.bparam, law.adaptive, law.dt, law.fe, law.fp, law.fsig,
                              law.rkind, law.rp, law.rtab, out[0], out[1], out[2], prev, 0.2,
                              1.5, out[3])
    return stage, meas, out


def test_same_values_as_the_separate_calls(core) -> None:
    law = core.law
    z = law.reset()
    prev = np.array([0.1, -0.1])
    stage, meas, (tau_raw, z_new, diag, tau) = _period(core, law, z, prev.copy())
    assert stage == STAGE_LIMITED
    ref_meas = np.zeros(12)
    assert core.estimator.measured_state(ref_meas) is None
    ref_tau_raw, ref_z, ref_diag = law.step(0.05, ref_meas, z)
    lim = TorqueLimiter(1.5, 100.0)
    lim.prev[:] = prev
    ref_tau = lim.apply(ref_tau_raw, 0.002)             # slew step 100 * 0.002 = 0.2
    # the same operations in the same order: equal, not merely close
    np.testing.assert_array_equal(meas, ref_meas)
    np.testing.assert_array_equal(tau_raw, ref_tau_raw)
    np.testing.assert_array_equal(z_new, ref_z)
    np.testing.assert_array_equal(diag, ref_diag)
    np.testing.assert_array_equal(tau, ref_tau)
    assert np.all(np.abs(tau - prev) <= 0.2 + 1e-12) and np.all(np.abs(tau) <= 1.5)


def test_nonfinite_state_stops_before_the_law(core) -> None:
    nominal = core.estimator.ekf.nominal.copy()
    nominal[5] = np.nan
    prev = np.array([0.3, 0.3])
    stage, meas, _ = _period(core, core.law, core.law.reset(), prev, nominal=nominal)
    assert stage == STAGE_MEASURED and not np.all(np.isfinite(meas))
    np.testing.assert_array_equal(prev, [0.3, 0.3])      # the limiter's memory untouched


def test_a_law_fault_is_not_limited(core) -> None:
    # a non-finite law state: the law's own fault code (or a non-finite torque), no limit
    z = core.law.reset()
    z[:] = np.nan
    prev = np.array([0.3, 0.3])
    stage, _, (tau_raw, _, diag, _) = _period(core, core.law, z, prev)
    assert stage == STAGE_LAW
    assert diag[0] != 0.0 or not np.all(np.isfinite(tau_raw))
    np.testing.assert_array_equal(prev, [0.3, 0.3])
