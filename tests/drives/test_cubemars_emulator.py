"""The CubeMars emulator on its own: one reply per frame taken on the master id (motor id
in byte 0), replies quantised and wrapped as the drive's, frames of another length not
taken, the motor mode, the MIT law's terms and limit, the CAN timeout, set-zero and its
silence, and the kernel filters."""

from __future__ import annotations

import math

import can
import pytest

import can_protocol.cubemars as cm
from hil_bench.emulator.factory import emulator_receive_filters, make_emulator
from tests.drives.cubemars_helpers import AK80_9, MASTER, cubemars_scenario


def _emu(changes=None):
    return make_emulator(cubemars_scenario(changes), noise=False)


def _replies(emu, now=0.002) -> list[can.Message]:
    return [m for m in emu.advance(now) if m.arbitration_id == MASTER and not m.is_extended_id]


def _send(emu, node: int, data: bytes, now: float) -> None:
    emu.handle(cm.message(node, data, timestamp=now), now)


def test_every_frame_taken_is_answered_once_on_the_master_id() -> None:
    emu = _emu()
    torque = cm.TorqueCommand(AK80_9)
    _send(emu, 10, torque.data(0.0), 0.0)
    _send(emu, 11, cm.ENTER_MOTOR_MODE, 0.0)
    _send(emu, 11, bytes(6), 0.0)                 # not a command: not taken, no answer
    r0, r1 = _replies(emu)
    assert (r0.dlc, r0.is_extended_id, r0.timestamp) == (8, False, 0.002)
    a, b = (cm.unpack_reply(bytes(r.data), AK80_9) for r in (r0, r1))
    assert (a.motor_id, b.motor_id) == (10, 11)
    # at rest, the reported position is the zero offset, wrapped to +-12.5 rad and quantised
    assert a.position == pytest.approx(2 * math.pi * 1.98, abs=12.5 / 65535)
    assert b.position == pytest.approx(-2 * math.pi * 0.75, abs=12.5 / 65535)
    assert (a.error, a.temperature) == (0, 35)
    assert _replies(emu, 0.004) == []              # nothing of its own accord


def test_wrapped_position_and_quantised_velocity() -> None:
    emu = _emu()
    emu.plant.y[9] = 0.2                             # joint 1: past +12.5 rad on the shaft
    emu.plant.y[11] = 1.234
    _send(emu, 10, cm.TorqueCommand(AK80_9).data(0.0), 0.0)
    (r,) = _replies(emu)
    rep = cm.unpack_reply(bytes(r.data), AK80_9)
    want = cm.wrap_position(2 * math.pi * 1.98 + 0.2, 12.5)
    assert want < -12.0
    assert rep.position == pytest.approx(want, abs=12.5 / 65535)
    assert rep.velocity == pytest.approx(1.234, abs=50 / 4095)
    assert rep.velocity != 1.234


def test_motor_mode_commands_and_torque_limit() -> None:
    emu = _emu({"cubemars_emulator": {"current_lag_s": 0.0, "torque_limit_nm": 3.0}})
    d = emu.drives.by_node[10]
    _send(emu, 10, cm.TorqueCommand(AK80_9).data(1.0), 0.0)
    assert not d.motor_mode and d.command.torque == 0.0    # ignored out of motor mode
    _send(emu, 10, cm.ENTER_MOTOR_MODE, 0.0)
    _send(emu, 10, cm.TorqueCommand(AK80_9).data(1.0), 0.0)
    assert d.motor_mode and d.step(0.001, 0.001) == pytest.approx(1.0, abs=0.005)
    _send(emu, 10, cm.TorqueCommand(AK80_9).data(10.0), 0.001)
    assert d.step(0.002, 0.001) == 3.0                     # the drive's own limit
    # the MIT law's position and velocity terms act too
    _send(emu, 10, cm.pack_command(0.5, 0.0, 0.2, 0.0, 0.0, AK80_9), 0.002)
    p, _ = d.shaft()
    assert not d.pure_torque
    c = d.command
    assert -3.0 < d.target() == pytest.approx(c.kp * (c.position - p) + c.torque, rel=1e-9)
    _send(emu, 10, cm.EXIT_MOTOR_MODE, 0.003)
    assert not d.motor_mode and d.step(0.004, 0.001) == 0.0


def test_can_timeout_leaves_motor_mode() -> None:
    emu = _emu()
    d = emu.drives.by_node[11]
    _send(emu, 11, cm.ENTER_MOTOR_MODE, 0.0)
    emu.advance(0.04)
    assert d.motor_mode
    emu.advance(0.06)
    assert not d.motor_mode
    assert d.tripped_at == pytest.approx(0.05)
    none = _emu({"cubemars_emulator": {"can_timeout_s": 0.0}})
    _send(none, 11, cm.ENTER_MOTOR_MODE, 0.0)
    none.advance(1.0)
    assert none.drives.by_node[11].motor_mode                      # older firmware: no timeout


def test_set_zero_and_its_silence() -> None:
    emu = _emu()
    _send(emu, 10, cm.SET_ZERO, 0.0)
    assert _replies(emu) == []
    _send(emu, 10, cm.TorqueCommand(AK80_9).data(0.0), 0.5)  # silent for a second
    assert _replies(emu, 0.502) == []
    _send(emu, 10, cm.TorqueCommand(AK80_9).data(0.0), 1.0)
    (r,) = _replies(emu, 1.002)
    assert cm.unpack_reply(bytes(r.data), AK80_9).position == pytest.approx(0.0, abs=1e-3)


def test_error_injection_is_in_the_replies() -> None:
    emu = _emu({"cubemars_emulator": {"faults": [
        {"kind": "over_temperature", "node": 11, "start_s": 0.0}]}})
    for n in (10, 11):
        _send(emu, n, cm.ENTER_MOTOR_MODE, 0.0)
    assert emu.t_release == 0.0
    emu.advance(0.002)
    _send(emu, 11, cm.TorqueCommand(AK80_9).data(0.0), 0.002)
    (r,) = _replies(emu, 0.004)
    rep = cm.unpack_reply(bytes(r.data), AK80_9)
    assert (rep.motor_id, rep.error, rep.temperature) == (11, 1, 90)
    assert not emu.drives.by_node[11].motor_mode


def test_receive_filters_are_the_drives_and_the_controllers_frames() -> None:
    sc = cubemars_scenario()
    ids = [f["can_id"] for f in emulator_receive_filters(sc)]
    assert 10 in ids and 11 in ids and MASTER not in ids
    assert all(f["can_mask"] == 0x7FF and not f["extended"]
               for f in emulator_receive_filters(sc))
