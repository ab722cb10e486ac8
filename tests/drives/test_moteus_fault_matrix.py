"""The moteus fault matrix (docs/drives.md), as the ODrive one: every injected servo
fault ends in frames with zero torque and then stop commands, both servos stopped (or
latched in their fault / timeout mode, which is zero torque), within 3 control periods of
the first reply that shows it (or of the missing-reply deadline), with the servo's own
fault name in the controller's fault reason; and a killed controller -> the emulated
moteus enters mode 11 (timeout) within its watchdog timeout + one period."""

from __future__ import annotations

import pytest

import can_protocol.moteus as mo
from hil_bench.hil.run import run_hil
from tests.drives.helpers import T, moteus_replies, moteus_scenario, moteus_zero_from

T_FAULT = 0.3
CASES = [
    ("motor_driver_fault", "drive_fault:1:MOTOR_DRIVER_FAULT"),
    ("under_voltage", "drive_fault:1:UNDER_VOLTAGE"),
    ("over_temperature", "drive_fault:1:OVER_TEMPERATURE"),
    ("encoder_fault", "drive_fault:1:ENCODER_FAULT"),
    # the commands carry the queries: lost commands are missing replies first
    ("watchdog_starve", "drive_stale:1:reply"),
    ("reply_stop", "drive_stale:1:reply"),
]
_STILL = (mo.Mode.STOPPED, mo.Mode.FAULT, mo.Mode.TIMEOUT)


@pytest.mark.parametrize(("kind", "reason"), CASES)
def test_injected_fault_zero_torque_and_stopped(kind, reason):
    sc = moteus_scenario({"moteus_emulator": {
        "faults": [{"kind": kind, "node": 1, "start_s": T_FAULT}]}})
    res = run_hil(sc, duration_s=T_FAULT + 0.2, keep_frames=True)
    assert res.final_state == "fault"
    assert res.fault_reason == reason
    emu = res.emulator
    t_inject = emu.drives.injected_at[1]
    assert t_inject == pytest.approx(emu.t_release + T_FAULT, abs=T)
    replies = [(t, n, v) for t, n, v in moteus_replies(res.frames) if n == 1]
    if kind in ("reply_stop", "watchdog_starve"):
        t_detect = max(t for t, _, _ in replies) + sc.drives.encoder_timeout_periods * T
    else:
        t_detect = min(t for t, _, v in replies
                       if v[mo.Register.MODE] in (mo.Mode.FAULT, mo.Mode.TIMEOUT))
    t_zero = moteus_zero_from(res.frames)
    assert t_zero - t_detect <= 3 * T + 1e-9, (t_zero, t_detect)
    # no feed-forward torque anywhere; a servo in mode 11 only damps toward zero velocity
    assert all(sv.mode in _STILL for sv in emu.drives.servos)
    assert all(sv.torque_motor == 0.0 for sv in emu.drives.servos if sv.mode != mo.Mode.TIMEOUT)
    if kind == "watchdog_starve":
        # the stop commands are lost too: the servo's own watchdog ends its torque
        sv = emu.drives.by_node[1]
        assert sv.mode == mo.Mode.TIMEOUT
        assert sv.tripped_at - t_inject <= sv.joint.watchdog_timeout_s + T + 1e-9
    # the controller stopped both servos: the healthy one is STOPPED
    assert emu.drives.servos[1].mode == mo.Mode.STOPPED
    t_stop = emu.drives.servos[1].stopped_at
    assert t_stop - t_detect <= 3 * T + 1e-9, (t_stop, t_detect)
    done = max(t_zero, t_stop)
    print(f"{kind}: {reason}; zero torque and both servos stopped "
          f"{round((done - t_detect) / T)} periods after the first sign on the bus, "
          f"{round((done - t_inject) / T)} after the injection")


def test_timeout_mode_in_a_reply_is_named_timeout():
    # commands lost for 60 ms (longer than the 50 ms watchdog), the controller's reply
    # timeout set longer than that: the first reply after the loss shows mode 11
    sc = moteus_scenario({"drives": {"encoder_timeout_periods": 50},
                          "runtime": {"stale_periods": 50},
                          "moteus_emulator": {"faults": [{"kind": "watchdog_starve",
                                                          "node": 1, "start_s": T_FAULT,
                                                          "duration_s": 0.06}]}})
    res = run_hil(sc, duration_s=T_FAULT + 0.2, keep_frames=True)
    assert res.fault_reason == "drive_fault:1:TIMEOUT"
    sv = res.emulator.drives.by_node[1]
    assert sv.tripped_at is not None
    assert sv.tripped_at - sv.last_command == pytest.approx(sv.joint.watchdog_timeout_s)


def test_a_latched_fault_is_left_only_by_stop():
    sc = moteus_scenario({"moteus_emulator": {
        "faults": [{"kind": "motor_driver_fault", "node": 3, "start_s": 0.1}]}})
    res = run_hil(sc, duration_s=0.3)
    sv = res.emulator.drives.by_node[3]
    assert res.fault_reason == "drive_fault:3:MOTOR_DRIVER_FAULT"
    # the controller's stop commands reached it, but a fault stays until stop, and stop
    # is what the controller sent: the servo is stopped with its code cleared
    assert sv.mode == mo.Mode.STOPPED and sv.fault == 0
    sv.set_fault(33, 1.0)
    sv.set_mode(mo.Mode.POSITION, 1.0)
    assert sv.mode == mo.Mode.FAULT          # a position command does not leave it
    sv.set_mode(mo.Mode.STOPPED, 1.0)
    assert sv.mode == mo.Mode.STOPPED and sv.fault == 0


def test_killed_controller_servos_enter_timeout_mode():
    sc = moteus_scenario()
    res = run_hil(sc, duration_s=0.8, kill_controller_at=0.4)
    t_kill = res.emulator.t_release + 0.4
    for sv, (last, tripped) in zip(res.emulator.drives.servos, res.watchdog, strict=True):
        timeout = sv.joint.watchdog_timeout_s
        assert sv.mode == mo.Mode.TIMEOUT
        assert tripped is not None
        assert tripped - t_kill <= timeout + T + 1e-9
        assert timeout - 1e-9 <= tripped - last <= timeout + 1e-9
    print(f"mode 11 {[(t - c) * 1e3 for c, t in res.watchdog]} ms after the last command "
          f"(watchdog {sc.drives.joints[0].watchdog_timeout_s * 1e3:.0f} ms)")
