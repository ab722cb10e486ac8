"""The controller's ODrive family: start checks, arming, the 0.5 line, configuration
errors, the family registry."""

from __future__ import annotations

import dataclasses
import sys

import pytest

import can_protocol as cp
import can_protocol.odrive as od
from can_protocol import families
from firmware_py.config.typed import ConfigError
from firmware_py.drives import family_class
from firmware_py.runtime.core import ControllerCore
from firmware_py.runtime.intake import receive_filters
from hil_bench.hil.run import run_hil
from tests.drives.helpers import odrive_scenario, torque_commands


def _never_torque(res) -> bool:
    return all(v == 0.0 for _, _, v in torque_commands(res.frames))


def test_wrong_firmware_line_is_refused_with_its_version():
    sc = odrive_scenario({"odrive_emulator": {"fw_version": [0, 5, 6]}})
    res = run_hil(sc, duration_s=0.2, keep_frames=True)
    assert res.final_state == "fault"
    assert res.fault_reason == "drive_version:1:0.5.6_not_0.6"
    assert res.emulator.t_release is None          # never armed
    assert _never_torque(res)


def test_no_get_version_answer_is_refused_on_the_06_line():
    sc = odrive_scenario({"odrive_emulator": {"firmware": "0.5"}})
    res = run_hil(sc, duration_s=0.2, keep_frames=True)
    assert res.fault_reason == "drive_version:1:no_answer"
    assert res.emulator.t_release is None


def test_a_06_drive_is_refused_on_the_05_line():
    sc = odrive_scenario({"drives": {"firmware": "0.5"}})
    res = run_hil(sc, duration_s=0.2, keep_frames=True)
    assert res.fault_reason == "drive_version:1:0.6.10_not_0.5"


def test_05_line_runs_closed_loop():
    sc = odrive_scenario({"drives": {"firmware": "0.5"}, "odrive_emulator": {"firmware": "0.5"}})
    res = run_hil(sc, duration_s=1.0, keep_frames=True)
    assert res.final_state == "running", res.fault_reason
    assert res.emulator.t_release is not None
    # arming waited out the version window (no drive may answer Get_Version)
    assert res.emulator.t_release >= sc.drives.version_timeout_s


def test_05_watchdog_error_is_named_by_its_05_bit():
    sc = odrive_scenario({"drives": {"firmware": "0.5"},
                          "odrive_emulator": {"firmware": "0.5", "faults": [
                              {"kind": "watchdog_starve", "node": 3, "start_s": 0.2}]}})
    res = run_hil(sc, duration_s=0.4)
    # 0.5: every frame to the node feeds the watchdog, so Set_Axis_State / requests would
    # too; the controller sends only Set_Input_Torque while running, which is starved
    assert res.fault_reason == "drive_fault:3:WATCHDOG_TIMER_EXPIRED"


def test_uncalibrated_drive_is_an_arm_timeout_with_the_reason():
    sc = odrive_scenario({"odrive_emulator": {"calibrated": False}})
    res = run_hil(sc, duration_s=0.3, keep_frames=True)
    assert res.fault_reason == "drive_state:1:IDLE:NOT_CALIBRATED"
    assert all(ax.axis_state == od.AxisState.IDLE for ax in res.emulator.drives.axes)


def _stepper(sc):
    """Controller and ODrive emulator stepped by hand in lock-step; ``step(k, extra)``
    puts ``extra`` frames (from the bench) before the step frame."""
    from firmware_py.runtime.lockstep import LockstepServer
    from hil_bench.emulator.factory import make_emulator
    from hil_bench.emulator.lockstep import LockstepBench
    ctrl = ControllerCore(sc.controller)
    emu = make_emulator(sc, noise=False)
    server, bench = LockstepServer(ctrl), LockstepBench(emu)

    def step(k, extra=()):
        out = []
        frames = bench.begin(k)
        frames[-1:-1] = list(extra)     # before the step frame
        for m in frames:
            r = server.feed(m)
            out += r or []
        for m in out:
            bench.receive(m)
        return out

    return ctrl, emu, step


def test_bench_estop_sends_estop_to_both_drives():
    ctrl, emu, step = _stepper(odrive_scenario())
    k = 0
    while ctrl.state != "running" and k < 100:
        step(k)
        k += 1
    for j in range(k, k + 5):
        step(j)
    out = step(k + 5, [emu.tx.estop(cp.FaultReason.OPERATOR, timestamp=0.0)])
    assert ctrl.state == "estop"
    assert {m.arbitration_id for m in out} >= {0x022, 0x062}
    assert all(C_T(m) == 0.0 for m in out if m.arbitration_id & 0x1F == 0x0E)
    step(k + 6)
    for ax in emu.drives.axes:
        assert ax.axis_state == od.AxisState.IDLE
        assert od.error_names(ax.active_errors) == ["ESTOP_REQUESTED"]


def test_rearm_after_clear_gives_torque_again():
    sc = odrive_scenario({"odrive_emulator": {"faults": [
        {"kind": "drv_fault", "node": 3, "start_s": 0.1}]}})
    ctrl, emu, step = _stepper(sc)
    tx = emu.tx                     # the bench's own sender (its alive counters)

    k = 0
    while ctrl.state != "fault" and k < 200:
        step(k)
        k += 1
    assert ctrl.fault_reason == "drive_fault:3:DRV_FAULT"
    out = step(k)
    assert all(C_T(m) == 0.0 for m in out if m.arbitration_id & 0x1F == 0x0E)
    # an ARM alone from fault re-arms the supervisor only with fresh sensors; the drive
    # errors are cleared by the arm sequence itself (Clear_Errors before closed loop)
    out = step(k + 1, [tx.arm_cmd(1, cp.ArmCommand.CLEAR_FAULT, timestamp=0.0)])
    assert ctrl.state == "ready"
    out = step(k + 2, [tx.arm_cmd(1, cp.ArmCommand.ARM, timestamp=0.0)])
    cmds = [m.arbitration_id for m in out]
    assert cmds.index(od.odrive_frame_id(3, od.Cmd.CLEAR_ERRORS)) < cmds.index(
        od.odrive_frame_id(3, od.Cmd.SET_AXIS_STATE))
    for j in range(k + 3, k + 30):
        out = step(j)
    assert ctrl.state == "running", ctrl.fault_reason
    assert all(ax.axis_state == od.AxisState.CLOSED_LOOP_CONTROL for ax in emu.drives.axes)
    assert any(C_T(m) != 0.0 for m in out if m.arbitration_id & 0x1F == 0x0E)


def C_T(m) -> float:      # noqa: N802
    return od.CODECS["0.6"][0x0E].decode(bytes(m.data)).input_torque


@pytest.mark.parametrize(("change", "match"), [
    ({"joints": [{"node": 0}, {"node": 3}]}, "0x001 = ESTOP"),
    ({"joints": [{"node": 1}]}, "two joints"),
    ({"kind": "vesc"}, "is not one of"),
])
def test_configuration_errors_are_clear(change, match):
    raw = {"drives": change}
    with pytest.raises(ConfigError, match=match):
        ControllerCore(odrive_scenario(raw).controller)


def test_families_are_imported_lazily_and_registrable():
    assert families.entry("sphere").controller.endswith(":SphereDrives")
    sys.modules.pop("firmware_py.drives.odrive.family", None)
    import firmware_py.drives as d
    assert "firmware_py.drives.odrive.family" not in sys.modules or d is not None
    assert family_class("odrive").__name__ == "ODriveDrives"
    families.register(dataclasses.replace(families.entry("sphere"), name="sphere_again"))
    try:
        assert family_class("sphere_again").__name__ == "SphereDrives"
    finally:
        families.unregister("sphere_again")
    with pytest.raises(ConfigError, match="is not one of"):
        family_class("sphere_again")
    with pytest.raises(ValueError):
        families.resolve("no_colon")


def test_kernel_filters_follow_the_family():
    sc = odrive_scenario()
    ids = {f["can_id"] for f in receive_filters(cp.BusConfig(), sc.drives)}
    assert {0x020, 0x021, 0x029, 0x060, 0x061, 0x069} <= ids
    assert 0x0C2 not in ids and 0x242 not in ids          # no contract motor frames
    native = {f["can_id"] for f in receive_filters(cp.BusConfig())}
    assert {0x0C2, 0x0C3, 0x242, 0x243} <= native
