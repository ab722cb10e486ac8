"""The CubeMars fault matrix (docs/drives.md), as the ODrive and moteus ones: every
injected drive fault (each error code, a drive that stops answering, frames to it lost)
ends in commands of zero torque and exit-motor-mode frames to both drives, both drives
out of motor mode, within 3 control periods of the first reply that shows it (or of the
missing-reply deadline), with the drive's own error name in the controller's fault
reason; and a killed controller -> the emulated drives leave motor mode by their CAN
timeout."""

from __future__ import annotations

import pytest

import can_protocol.cubemars as cm
from hil_bench.hil.run import run_hil
from tests.drives.cubemars_helpers import T, cubemars_scenario, replies, to_drives, zero_from

T_FAULT = 0.3
CASES = [
    ("over_temperature", "drive_fault:10:OVER_TEMPERATURE"),
    ("over_current", "drive_fault:10:OVER_CURRENT"),
    ("over_voltage", "drive_fault:10:OVER_VOLTAGE"),
    ("under_voltage", "drive_fault:10:UNDER_VOLTAGE"),
    ("encoder_fault", "drive_fault:10:ENCODER_FAULT"),
    ("phase_current_unbalance", "drive_fault:10:PHASE_CURRENT_UNBALANCE"),
    ("reply_stop", "drive_stale:10:reply"),
    ("command_loss", "drive_stale:10:reply"),
]


@pytest.mark.parametrize(("kind", "reason"), CASES)
def test_injected_fault_zero_torque_and_motor_mode_exited(kind, reason):
    sc = cubemars_scenario({"cubemars_emulator": {
        "faults": [{"kind": kind, "node": 10, "start_s": T_FAULT}]}})
    res = run_hil(sc, duration_s=T_FAULT + 0.2, keep_frames=True)
    assert res.final_state == "fault"
    assert res.fault_reason == reason
    emu = res.emulator
    t_inject = emu.drives.injected_at[10]
    assert t_inject == pytest.approx(emu.t_release + T_FAULT, abs=T)
    mine = [(t, r) for t, r in replies(res.frames) if r.motor_id == 10]
    if kind in ("reply_stop", "command_loss"):
        t_detect = max(t for t, _ in mine) + sc.drives.encoder_timeout_periods * T
    else:
        t_detect = min(t for t, r in mine if r.error)
        assert cm.error_name(next(r.error for t, r in mine if r.error)) == reason.split(":")[2]
    t_zero = zero_from(res.frames)
    assert t_zero - t_detect <= 3 * T + 1e-9, (t_zero, t_detect)
    exits = {n: t for t, n, d in to_drives(res.frames) if d == cm.EXIT_MOTOR_MODE}
    assert sorted(exits) == [10, 11]
    assert max(exits.values()) - t_detect <= 3 * T + 1e-9, (exits, t_detect)
    # both drives out of motor mode, no torque at either
    assert not any(d.motor_mode for d in emu.drives.units)
    assert all(d.torque == 0.0 for d in emu.drives.units)
    healthy = emu.drives.by_node[11]
    assert healthy.exited_at - t_detect <= 3 * T + 1e-9
    faulted = emu.drives.by_node[10]
    if kind == "command_loss":
        # the exit frame is lost too: the drive's own CAN timeout ends its torque
        assert faulted.tripped_at - t_inject <= sc.cubemars_emulator.can_timeout_s + T + 1e-9
    elif kind == "reply_stop":
        assert faulted.exited_at - t_detect <= 3 * T + 1e-9
    else:
        assert faulted.exited_at == pytest.approx(t_inject)   # the error left motor mode
    done = max(t_zero, max(exits.values()))
    print(f"{kind}: {reason}; zero torque and motor mode exited "
          f"{round((done - t_detect) / T)} periods after the first sign on the bus, "
          f"{round((done - t_inject) / T)} after the injection")


def test_an_error_that_ends_lets_the_drive_enter_motor_mode_again():
    sc = cubemars_scenario({"cubemars_emulator": {"faults": [
        {"kind": "under_voltage", "node": 11, "start_s": 0.1, "duration_s": 0.05}]}})
    res = run_hil(sc, duration_s=0.3)
    drive = res.emulator.drives.by_node[11]
    assert res.fault_reason == "drive_fault:11:UNDER_VOLTAGE"
    assert drive.error == 0 and not drive.motor_mode
    drive.take(cm.ENTER_MOTOR_MODE, 1.0)
    assert drive.motor_mode
    drive.set_error(4, 1.1)
    assert not drive.motor_mode
    drive.take(cm.ENTER_MOTOR_MODE, 1.2)
    assert not drive.motor_mode              # refused while the error is reported


def test_killed_controller_drives_leave_motor_mode_by_their_can_timeout():
    sc = cubemars_scenario()
    res = run_hil(sc, duration_s=0.8, kill_controller_at=0.4)
    t_kill = res.emulator.t_release + 0.4
    timeout = sc.cubemars_emulator.can_timeout_s
    for d, (last, tripped) in zip(res.emulator.drives.units, res.watchdog, strict=True):
        assert not d.motor_mode and d.torque == 0.0
        assert tripped is not None
        assert tripped - t_kill <= timeout + T + 1e-9
        assert tripped - last == pytest.approx(timeout)
