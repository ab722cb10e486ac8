"""Position fixes over the bus: the emulator's localizer, the PositionFix frame, the EKF's
delayed-fix update, the Degraded flag of the status frame and the localizer fault."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import can_protocol as cp
from hil_bench.hil.run import run_hil
from hil_bench.scenario import load_scenario, scenario_path


def _scenario(**sim):
    sc = load_scenario(scenario_path("hil_localizer"))
    if sim:
        sc = dataclasses.replace(sc, localizer_sim=dataclasses.replace(sc.localizer_sim, **sim))
    return sc


def _status(frames):
    rx = cp.Receiver(cp.BusConfig())
    fid = cp.frame_id(cp.BusConfig(), cp.Function.CONTROLLER_STATUS, 1)
    return [(m.timestamp, rx.decode(m)) for m in frames if m.arbitration_id == fid]


def test_initial_error_corrected_over_the_bus() -> None:
    res = run_hil(_scenario(), duration_s=2.0, keep_frames=True)
    assert res.final_state == "running"
    est_err = np.hypot(res.meas[:, 0] - res.y[:, 0], res.meas[:, 1] - res.y[:, 1])
    assert est_err[0] > 0.29                     # released before the first fix arrived
    assert est_err[res.t > 0.3].max() < 0.01
    fix_id = cp.frame_id(cp.BusConfig(), cp.Function.POSITION_FIX, 6)
    fixes = [m for m in res.frames if m.arbitration_id == fix_id]
    assert len(fixes) > 90                       # 50 Hz from boot
    # the first fix comes 40 ms after boot, within degraded_after_s: never degraded
    status = _status(res.frames)
    assert len(status) > 10 and not any(s.degraded for _, s in status)


@pytest.mark.slow
def test_fixes_that_stop_make_the_estimate_degraded_and_recover() -> None:
    res = run_hil(_scenario(stop_s=1.5, resume_s=3.0), duration_s=4.5, keep_frames=True)
    assert res.final_state == "running" and res.fault_reason is None
    status = _status(res.frames)
    t0 = status[0][0]
    flags = [(t - t0, s.degraded) for t, s in status]
    assert any(d for t, d in flags if 2.2 < t < 3.0)
    assert not any(d for t, d in flags if 3.3 < t)
    assert not any(d for t, d in flags if 0.5 < t < 1.9)


@pytest.mark.slow
def test_localizer_fault_only_if_configured() -> None:
    sc = _scenario(stop_s=1.0)
    sc = dataclasses.replace(sc, localizer=dataclasses.replace(sc.localizer, fault_after_s=1.0))
    res = run_hil(sc, duration_s=3.0)
    assert res.final_state == "fault" and res.fault_reason == "localizer_stale"
    assert np.all(res.tau_cmd[-10:] == 0.0)
