"""The ODrive fault matrix (docs/drives.md): every injected drive fault ends in a zero
torque command to both drives and both axes in IDLE within 3 control periods of the
first frame that shows it (or of the missing-heartbeat deadline), with the drive's own
error name in the controller's fault reason; and a killed controller is disarmed by the
emulated ODrive's watchdog within watchdog_timeout + one period.

The controller learns of a drive's error only from the drive's next heartbeat, so the
latency from the injection itself is up to one heartbeat period more (the faulted axis
disarms itself at once): with a 20 ms heartbeat up to 9 periods; with the shipped 5 ms
(and 2 ms) heartbeat within 3 periods of the injection too, at every phase.
"""

from __future__ import annotations

import pytest

import can_protocol.odrive as od
from hil_bench.hil.run import run_hil
from tests.drives.helpers import T, heartbeats, odrive_scenario, zero_from

T_FAULT = 0.5
CASES = [
    ("drv_fault", "drive_fault:1:DRV_FAULT"),
    ("undervoltage", "drive_fault:1:DC_BUS_UNDER_VOLTAGE"),
    ("motor_over_temp", "drive_fault:1:MOTOR_OVER_TEMP"),
    ("watchdog_starve", "drive_fault:1:WATCHDOG_TIMER_EXPIRED"),
    ("heartbeat_stop", "drive_stale:1:heartbeat"),
    ("duplicate_node", "drive_conflict:1:duplicate_node"),
]


def _run(kind: str, hb_ms: int):
    sc = odrive_scenario({
        "odrive_emulator": {"heartbeat_msg_rate_ms": hb_ms,
                            "faults": [{"kind": kind, "node": 1, "start_s": T_FAULT}]},
        "drives": {"heartbeat_period_s": hb_ms * 1e-3}})
    return sc, run_hil(sc, duration_s=T_FAULT + 0.25, keep_frames=True)


def _detected_at(kind: str, res, sc, t_inject: float) -> float:
    hbs = [(t, n, hb) for t, n, hb in heartbeats(res.frames) if t >= t_inject - 1e-9]
    if kind == "heartbeat_stop":
        before = [t for t, n, _ in heartbeats(res.frames) if n == 1 and t < t_inject - 1e-9]
        return before[-1] + sc.drives.heartbeat_limit_s
    if kind == "duplicate_node":
        return min(t for t, n, _ in hbs if n == 1)
    return min(t for t, n, hb in hbs if n == 1 and hb.axis_error)


@pytest.mark.parametrize("hb_ms", [20, 5, 2])
@pytest.mark.parametrize(("kind", "reason"), CASES)
def test_injected_fault_zero_torque_and_idle(kind, reason, hb_ms):
    sc, res = _run(kind, hb_ms)
    assert res.final_state == "fault"
    assert res.fault_reason == reason
    emu = res.emulator
    t_inject = emu.drives.injected_at[1]
    assert t_inject == pytest.approx(emu.t_release + T_FAULT, abs=T)
    t_detect = _detected_at(kind, res, sc, t_inject)
    t_zero = zero_from(res.frames)
    assert t_zero - t_detect <= 3 * T + 1e-9, (t_zero, t_detect)
    assert all(ax.axis_state == od.AxisState.IDLE for ax in emu.drives.axes)
    t_idle = max(ax.idle_at for ax in emu.drives.axes)
    assert t_idle - t_detect <= 3 * T + 1e-9, (t_idle, t_detect)
    done = max(t_zero, t_idle)
    print(f"{kind} hb={hb_ms} ms: {reason}; zero torque and both IDLE "
          f"{round((done - t_detect) / T)} periods after the first sign on the bus, "
          f"{round((done - t_inject) / T)} after the injection")
    if hb_ms <= 5 and kind not in ("watchdog_starve", "heartbeat_stop"):
        assert done - t_inject <= 3 * T + 1e-9


def test_killed_controller_is_disarmed_by_the_watchdog():
    sc = odrive_scenario()
    res = run_hil(sc, duration_s=1.0, kill_controller_at=0.5)
    timeout = sc.odrive_emulator.watchdog_timeout_s
    t_kill = res.emulator.t_release + 0.5
    for ax in res.emulator.drives.axes:
        assert ax.axis_state == od.AxisState.IDLE
        assert ax.active_errors & od.WATCHDOG_BIT["0.6"]
    for last, tripped in res.watchdog:
        assert tripped is not None
        assert tripped - t_kill <= timeout + T + 1e-9
        assert tripped - last <= timeout + T + 1e-9
        assert tripped - last >= timeout - 1e-9
    print(f"watchdog tripped {[(t - c) * 1e3 for c, t in res.watchdog]} ms after the last "
          f"Set_Input_Torque (timeout {timeout * 1e3:.0f} ms)")


@pytest.mark.parametrize("phase_ms", [0, 1, 2, 3, 4])
def test_error_within_three_periods_of_the_injection_at_any_heartbeat_phase(phase_ms):
    """The shipped 5 ms heartbeat: wherever the error falls in the heartbeat period, both
    drives get zero torque and IDLE within 3 control periods of the error itself."""
    start = T_FAULT + phase_ms * 1e-3
    sc = odrive_scenario({"odrive_emulator": {
        "faults": [{"kind": "drv_fault", "node": 1, "start_s": start}]}})
    assert sc.odrive_emulator.heartbeat_msg_rate_ms == 5
    res = run_hil(sc, duration_s=start + 0.1, keep_frames=True)
    assert res.fault_reason == "drive_fault:1:DRV_FAULT"
    emu = res.emulator
    t_inject = emu.drives.injected_at[1]
    done = max(zero_from(res.frames), max(ax.idle_at for ax in emu.drives.axes))
    assert all(ax.axis_state == od.AxisState.IDLE for ax in emu.drives.axes)
    assert done - t_inject <= 3 * T + 1e-9, (done, t_inject)
