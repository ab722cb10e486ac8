"""The console's bus model, fed frames built by the contract's sender (no UI, no bus)."""

from __future__ import annotations

import math

import can
import pytest

import can_protocol as cp
import can_protocol.odrive as od
from can_protocol.budget import classic_frame_bits
from firmware_py.config.drives import DrivesConfig, JointDrive
from firmware_py.drives.odrive.config import ODriveDrivesConfig
from firmware_py.monitor.model import BusModel, fault_text
from firmware_py.monitor.render import STATE_STYLE, controller_panel

CFG = cp.BusConfig()


def _stamp(msg: can.Message, t: float) -> can.Message:
    msg.timestamp = t
    return msg


def _run(model: BusModel, n: int = 500, period: float = 0.002) -> None:
    imu = cp.Sender(CFG, own_node=CFG.imu)
    ctrl = cp.Sender(CFG, own_node=CFG.controller)
    for k in range(n):
        t = k * period
        model.feed(_stamp(imu.imu_gyro(0.3, 0.4, 0.0), t), wall=100.0 + t)
        model.feed(_stamp(ctrl.torque_cmd(CFG.motors[0], 0.5 + k * 1e-3), t), wall=100.0 + t)


def test_rate_age_and_plots_of_a_500_hz_stream() -> None:
    m = BusModel()
    _run(m)
    s = m.snapshot(wall=100.0 + 0.998 + 0.011)        # 11 ms after the last frame
    rows = {r.name: r for r in s.streams}
    assert rows["imu_gyro"].frames == 500
    # a full window: the 495 frames stamped within the last second (0.010 .. 0.998 s)
    assert rows["imu_gyro"].rate_hz == pytest.approx(495.0, rel=1e-9)
    young = BusModel()                                        # younger than the window
    _run(young, n=250)
    rows_young = {r.name: r for r in young.snapshot(wall=100.0 + 0.498).streams}
    assert rows_young["imu_gyro"].rate_hz == pytest.approx(500.0, rel=1e-9)
    assert rows["imu_gyro"].age_s == pytest.approx(0.011, abs=1e-9)
    assert s.period_s == pytest.approx(0.002, rel=1e-9) and s.period_jitter_s < 1e-9
    assert s.shell_rate[-1] == pytest.approx(0.5, abs=2e-3)             # |(0.3, 0.4, 0)|
    assert s.torque_cmd[0][-1] == pytest.approx(0.999, abs=1e-3)
    assert len(s.torque_cmd[0]) == 500 and not s.torque_cmd[1]
    # stale: no frame for 2 s, the rate reads 0 and the age grows
    late = m.snapshot(wall=100.0 + 3.0)
    assert {r.name: r for r in late.streams}["imu_gyro"].rate_hz == 0.0
    assert {r.name: r for r in late.streams}["imu_gyro"].age_s > 2.0


def test_bus_load_is_the_stuffed_bits_over_the_window() -> None:
    m = BusModel()
    _run(m)
    s = m.snapshot(wall=100.0 + 0.998)
    # 500 gyro frames (8 bytes) and 500 torque commands (4 bytes), all within 1 s
    bits = 500 * classic_frame_bits(8) + 500 * classic_frame_bits(4)
    assert s.busload == pytest.approx(bits / 1e6, rel=1e-12)


def test_e2e_rejections_are_counted_per_stream_and_other_ids_apart() -> None:
    m = BusModel()
    tx = cp.Sender(CFG, own_node=CFG.imu)
    good = tx.imu_gyro(0.1, 0.0, 0.0)
    bad = tx.imu_gyro(0.1, 0.0, 0.0)
    bad.data[0] ^= 0xFF
    m.feed(_stamp(good, 0.0), 0.0)
    m.feed(_stamp(bad, 0.002), 0.002)
    m.feed(_stamp(can.Message(arbitration_id=0x7F0, data=b"\x00", is_extended_id=False),
                  0.003), 0.003)
    s = m.snapshot(0.004)
    row = {r.name: r for r in s.streams}["imu_gyro"]
    assert (row.frames, row.rejected, row.last_reject) == (1, 1, "crc")
    assert s.other_ids == 1


def test_controller_fault_is_named_with_its_stream_and_kept_in_the_history() -> None:
    m = BusModel()
    tx = cp.Sender(CFG, own_node=CFG.controller)
    m.feed(_stamp(tx.controller_status(cp.ControllerState.RUNNING, cp.FaultReason.NONE),
                  0.0), 0.0)
    m.feed(_stamp(tx.controller_status(cp.ControllerState.FAULT, cp.FaultReason.SENSOR_STALE,
                                       int(cp.Function.IMU_GYRO), overruns=3), 0.1), 0.1)
    s = m.snapshot(0.2)
    assert s.state == "FAULT" and s.fault == "SENSOR_STALE (IMU_GYRO)" and s.overruns == 3
    assert s.faults[-1].text == "controller FAULT: SENSOR_STALE (IMU_GYRO)"
    assert [e.text for e in s.history] == ["controller RUNNING",
                                           "controller FAULT: SENSOR_STALE (IMU_GYRO)"]
    assert m.state_wall == 0.1
    assert fault_text(cp.FaultReason.OVERRUN, 0) == "OVERRUN"


def test_holding_is_shown_by_name_and_is_not_a_fault() -> None:
    m = BusModel()
    tx = cp.Sender(CFG, own_node=CFG.controller)
    m.command_sent("arm", wall=0.0)
    for k, state in enumerate([cp.ControllerState.RUNNING, cp.ControllerState.HOLDING,
                               cp.ControllerState.HOLDING, cp.ControllerState.RUNNING]):
        m.feed(_stamp(tx.controller_status(state, cp.FaultReason.NONE), 0.1 * k), 0.1 * k)
        if k == 2:
            held = m.snapshot(0.25)
    assert held.state == "HOLDING" and held.fault == "" and not held.faults
    assert "HOLDING" in controller_panel(held).plain
    assert [e.text for e in m.snapshot(0.35).history if e.text.startswith("controller")] == [
        "controller RUNNING", "controller HOLDING", "controller RUNNING"]
    assert m.snapshot(0.35).command.state == "RUNNING"        # the arm command confirmed
    assert STATE_STYLE["HOLDING"] != STATE_STYLE["FAULT"]


def test_a_target_point_is_shown_in_the_reference_lines() -> None:
    from firmware_py.monitor.render import estimator_panel

    m = BusModel()
    op = cp.Sender(CFG, own_node=CFG.bench)
    m.feed(_stamp(op.target_point(CFG.controller, 1.25, -0.5, 0.3), 1.0), 1.0)
    s = m.snapshot(1.5)
    assert s.target == pytest.approx((1.25, -0.5, 0.3, 0.5))
    text = estimator_panel(s).plain
    assert "reference (target) x +1.250 y -0.500 m  at 0.30 m/s  age 500 ms" in text
    assert "no setpoints" not in text


def test_a_command_is_confirmed_by_the_expected_state_only() -> None:
    m = BusModel()
    tx = cp.Sender(CFG, own_node=CFG.controller)
    m.command_sent("estop", wall=1.0)
    m.feed(_stamp(tx.controller_status(cp.ControllerState.RUNNING, cp.FaultReason.NONE),
                  1.01), 1.01)
    assert m.snapshot(1.02).command.confirmed is None
    m.feed(_stamp(tx.controller_status(cp.ControllerState.ESTOP, cp.FaultReason.OPERATOR),
                  1.03), 1.03)
    c = m.snapshot(1.04).command
    assert (c.command, c.state, c.confirmed) == ("estop", "ESTOP", 1.03)
    with pytest.raises(ValueError, match="not one of"):
        m.command_sent("launch", wall=2.0)


def test_sphere_drive_states_and_errors_by_name() -> None:
    m = BusModel()
    tx = cp.Sender(CFG, own_node=CFG.motors[1])
    m.feed(_stamp(tx.motor_status(CFG.motors[1], cp.MotorState.ARMED, cp.MotorFault.NONE,
                                  0.25, 1.0, 24.0), 0.0), 0.0)
    m.feed(_stamp(tx.motor_status(CFG.motors[1], cp.MotorState.FAULT,
                                  cp.MotorFault.OVER_CURRENT, 0.0, 0.0, 24.0), 0.02), 0.02)
    s = m.snapshot(0.03)
    d = s.drives[1]
    assert (d.state, d.errors, d.faulted) == ("FAULT", "OVER_CURRENT", True)
    assert s.torque_applied[1] == (0.25, 0.0)
    assert s.history[-1].text == "motor 1 (node 3): ARMED -> FAULT (OVER_CURRENT)"


def test_odrive_adapter_names_axis_state_and_error_bits() -> None:
    drives = ODriveDrivesConfig(joints=(JointDrive(node=10, gear_ratio=9.0),
                                        JointDrive(node=11, gear_ratio=9.0, direction=-1)))
    m = BusModel(drives=drives)
    hb = od.CODECS["0.6"][od.Cmd.HEARTBEAT]
    enc = od.CODECS["0.6"][od.Cmd.GET_ENCODER_ESTIMATES]
    err = od.WATCHDOG_BIT["0.6"]
    m.feed(od.message(11, od.Cmd.HEARTBEAT, hb.encode(0, od.AxisState.CLOSED_LOOP_CONTROL,
                                                      0, 0), timestamp=0.0), 0.0)
    m.feed(od.message(11, od.Cmd.HEARTBEAT, hb.encode(err, od.AxisState.IDLE, 0, 0),
                      timestamp=0.01), 0.01)
    m.feed(od.message(11, od.Cmd.GET_ENCODER_ESTIMATES, enc.encode(0.9, 0.0),
                      timestamp=0.02), 0.02)
    s = m.snapshot(0.03)
    assert s.drives_family == "odrive"
    d = s.drives[1]
    assert (d.state, d.errors, d.faulted) == ("IDLE", "WATCHDOG_TIMER_EXPIRED", True)
    # 0.9 motor turns through 1:9, reversed: -0.1 joint turns
    assert s.angle[1][-1] == pytest.approx(-0.1 * 2 * math.pi, rel=1e-6)
    assert s.other_ids == 0                       # the ODrive ids are the adapter's
    rows = {r.name: r for r in s.streams}
    assert rows["odrive1_heartbeat"].frames == 2
    assert rows["odrive1_get_encoder_estimates"].frames == 1


def test_odrive_panel_needs_the_drives_table() -> None:
    with pytest.raises(ValueError, match=r"\[drives\]"):
        BusModel(drives=ODriveDrivesConfig())
    with pytest.raises(ValueError, match="no drive panel"):
        BusModel(drives=DrivesConfig(kind="stepper"))
