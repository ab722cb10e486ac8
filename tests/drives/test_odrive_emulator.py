"""The emulated ODrive on its own, frame by frame: what a user would check on a bench
with a real drive (DRIVES.md §3)."""

from __future__ import annotations

import math

import can
import pytest

import can_protocol.odrive as od
from hil_bench.emulator.core import EmulatorCore
from tests.drives.helpers import odrive_scenario

C = od.CODECS["0.6"]


def _emu(**changes):
    sc = odrive_scenario({"odrive_emulator": changes} if changes else None)
    return EmulatorCore(sc, noise=False, auto_arm=False)


def _send(emu, node, cmd, data=b"", now=0.0, rtr=False):
    if rtr:
        msg = od.request(node, cmd, timestamp=now)
    else:
        msg = od.message(node, cmd, data, timestamp=now)
    emu.handle(msg, now)


def _frames(emu, now, node=None, cmd=None):
    out = emu.advance(now)
    return [m for m in out if m.arbitration_id < 0x800 and
            (node is None or m.arbitration_id >> 5 == node) and
            (cmd is None or m.arbitration_id & 0x1F == cmd)]


def _hb(emu, now, node=1):
    # the heartbeat answer to an RTR, decoded
    _send(emu, node, od.Cmd.HEARTBEAT, now=now, rtr=True)
    (m,) = _frames(emu, now, node, od.Cmd.HEARTBEAT)[-1:]
    return C[od.Cmd.HEARTBEAT].decode(bytes(m.data))


def test_cyclic_rates_ids_and_dlc():
    emu = _emu(heartbeat_msg_rate_ms=20)
    frames = []
    for k in range(51):
        frames += emu.advance(k * 0.002)
    enc = [m for m in frames if m.arbitration_id in (0x029, 0x069)]
    hb = [m for m in frames if m.arbitration_id in (0x021, 0x061)]
    assert len(enc) == 2 * 51 and all(m.dlc == 8 for m in enc)
    assert len(hb) == 2 * 6 and all(m.dlc == 8 for m in hb)        # 0, 20, ..., 100 ms
    assert sorted({m.timestamp for m in hb}) == pytest.approx([0.0, 0.02, 0.04, 0.06,
                                                                0.08, 0.1])


def test_rtr_and_dlc0_requests_are_answered():
    emu = _emu()
    emu.advance(0.0)
    _send(emu, 1, od.Cmd.GET_VERSION, rtr=True)
    _send(emu, 3, od.Cmd.GET_BUS_VOLTAGE_CURRENT, b"")          # DLC 0 request
    out = _frames(emu, 0.002)
    (ver,) = [m for m in out if m.arbitration_id == 0x020]
    v = C[od.Cmd.GET_VERSION].decode(bytes(ver.data))
    assert (v.fw_version_major, v.fw_version_minor, v.fw_version_revision) == (0, 6, 10)
    (bus,) = [m for m in out if m.arbitration_id == 0x077]
    assert C[od.Cmd.GET_BUS_VOLTAGE_CURRENT].decode(bytes(bus.data)).bus_voltage == 24.0


def test_firmware_05_has_no_get_version():
    emu = _emu(firmware="0.5")
    emu.advance(0.0)
    _send(emu, 1, od.Cmd.GET_VERSION, rtr=True)
    assert not _frames(emu, 0.002, 1, od.Cmd.GET_VERSION)


def test_closed_loop_refused_while_not_calibrated_then_calibration():
    emu = _emu(calibrated=False, calibration_s=0.1)
    emu.advance(0.0)
    _send(emu, 1, od.Cmd.SET_AXIS_STATE, C[7].encode(8))
    hb = _hb(emu, 0.002)
    assert hb.axis_state == od.AxisState.IDLE
    assert hb.procedure_result == od.ProcedureResult.NOT_CALIBRATED
    _send(emu, 1, od.Cmd.SET_AXIS_STATE, C[7].encode(3), now=0.002)
    hb = _hb(emu, 0.004)
    assert (hb.axis_state, hb.procedure_result) == (od.AxisState.FULL_CALIBRATION_SEQUENCE,
                                                    od.ProcedureResult.BUSY)
    for k in range(3, 60):
        emu.advance(k * 0.002)
    hb = _hb(emu, 0.12)
    assert (hb.axis_state, hb.procedure_result) == (od.AxisState.IDLE,
                                                    od.ProcedureResult.SUCCESS)
    _send(emu, 1, od.Cmd.SET_AXIS_STATE, b"\x08", now=0.12)      # short frame, DLC 1
    assert _hb(emu, 0.122).axis_state == od.AxisState.CLOSED_LOOP_CONTROL


def _arm(emu, now=0.0):
    for n in (1, 3):
        _send(emu, n, od.Cmd.SET_CONTROLLER_MODE, C[0x0B].encode(1, 1), now)
        _send(emu, n, od.Cmd.CLEAR_ERRORS, b"", now)
        _send(emu, n, od.Cmd.SET_AXIS_STATE, C[7].encode(8), now)


def test_torque_limit_gearbox_direction_and_lag():
    emu = _emu(current_lag_s=0.0)
    emu.advance(0.0)
    _arm(emu)
    assert emu.t_release == 0.0
    _send(emu, 1, od.Cmd.SET_INPUT_TORQUE, C[0x0E].encode(1.0))       # above the 0.3 limit
    _send(emu, 3, od.Cmd.SET_INPUT_TORQUE, C[0x0E].encode(0.1))
    emu.advance(0.001)
    tau = emu.applied_torque
    assert tau[0] == pytest.approx(9.0 * 0.3)                      # direction +1
    assert tau[1] == pytest.approx(-9.0 * 0.1, rel=1e-6)           # direction -1


def test_current_loop_lag_is_first_order():
    emu = _emu(current_lag_s=0.001)
    emu.advance(0.0)
    _arm(emu)
    _send(emu, 1, od.Cmd.SET_INPUT_TORQUE, C[0x0E].encode(0.2))
    _send(emu, 3, od.Cmd.SET_INPUT_TORQUE, C[0x0E].encode(0.0))
    emu.advance(0.001)
    assert emu.drives.axes[0].torque_motor == pytest.approx(0.2 * (1 - math.exp(-1.0)), rel=1e-6)


def test_encoder_estimates_motor_side_quantised():
    emu = _emu(vel_noise_turns_s=0.0)
    (m1, m3) = sorted(_frames(emu, 0.0, cmd=od.Cmd.GET_ENCODER_ESTIMATES),
                      key=lambda m: m.arbitration_id)
    y = emu.plant.y
    pos1, vel1 = C[9].decode(bytes(m1.data))
    pos3, _ = C[9].decode(bytes(m3.data))
    want1 = 9.0 * y[9] / (2 * math.pi) + 0.3125
    want3 = -9.0 * y[10] / (2 * math.pi) - 1.75
    assert abs(pos1 - want1) <= 0.5 / 16384 + 1e-6
    assert abs(pos3 - want3) <= 0.5 / 16384 + 1e-6
    assert (pos1 * 16384) == pytest.approx(round(pos1 * 16384), abs=1e-3)
    assert vel1 == pytest.approx(9.0 * y[11] / (2 * math.pi), abs=1e-6)


def test_watchdog_feed_rules_06_and_expiry():
    emu = _emu()
    emu.advance(0.0)
    _arm(emu)
    for k in range(1, 20):                    # Clear_Errors does not feed on 0.6
        _send(emu, 1, od.Cmd.CLEAR_ERRORS, b"\x00", now=k * 0.002)
        _send(emu, 3, od.Cmd.SET_INPUT_TORQUE, C[0x0E].encode(0.0), now=k * 0.002)
        emu.advance(k * 0.002)
    for k in range(20, 30):
        _send(emu, 3, od.Cmd.SET_INPUT_TORQUE, C[0x0E].encode(0.0), now=k * 0.002)
        emu.advance(k * 0.002)
    ax1, ax3 = emu.drives.axes
    assert ax1.axis_state == od.AxisState.IDLE
    assert ax1.tripped_at == pytest.approx(0.05)
    assert ax1.active_errors == od.WATCHDOG_BIT["0.6"]
    assert ax3.axis_state == od.AxisState.CLOSED_LOOP_CONTROL


def test_watchdog_feed_rules_05_any_frame_feeds():
    emu = _emu(firmware="0.5")
    emu.advance(0.0)
    _arm(emu)
    for k in range(1, 40):
        for n in (1, 3):
            _send(emu, n, od.Cmd.GET_ENCODER_ESTIMATES, b"\x00" * 8, now=k * 0.002)
        emu.advance(k * 0.002)
    assert all(ax.axis_state == od.AxisState.CLOSED_LOOP_CONTROL for ax in emu.drives.axes)


def test_estop_latches_and_clear_errors_keeps_state():
    emu = _emu()
    emu.advance(0.0)
    _arm(emu)
    _send(emu, 1, od.Cmd.ESTOP, b"", now=0.002)
    hb = _hb(emu, 0.002)
    assert hb.axis_state == od.AxisState.IDLE
    assert od.error_names(hb.axis_error) == ["ESTOP_REQUESTED"]
    _send(emu, 1, od.Cmd.SET_AXIS_STATE, C[7].encode(8), now=0.004)   # refused: error active
    assert _hb(emu, 0.004).axis_state == od.AxisState.IDLE
    _send(emu, 1, od.Cmd.CLEAR_ERRORS, b"", now=0.006)
    hb = _hb(emu, 0.006)
    assert (hb.axis_error, hb.axis_state) == (0, od.AxisState.IDLE)


def test_sphere_contract_frames_are_ignored():
    import can_protocol as cp
    emu = _emu()
    emu.advance(0.0)
    tx = cp.Sender(cp.BusConfig(), own_node=1)
    for n in (2, 3):
        emu.handle(tx.arm_cmd(n, cp.ArmCommand.ARM, timestamp=0.0), 0.0)
    assert all(ax.axis_state == od.AxisState.IDLE for ax in emu.drives.axes)
    assert emu.t_release is None
    assert isinstance(emu.advance(0.002)[0], can.Message)
