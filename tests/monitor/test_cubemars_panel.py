"""The CubeMars drive adapter of the console fed frames built by ``can_protocol.cubemars``
(no UI, no bus): errors by name, the commanded mode, the joint side with wraps counted,
commands by what they ask, the streams."""

from __future__ import annotations

import math

import can
import pytest

import can_protocol.cubemars as cm
from firmware_py.config.drives import JointDrive
from firmware_py.drives.cubemars.config import CubeMarsDrivesConfig
from firmware_py.monitor import render
from firmware_py.monitor.model import BusModel

AK80_9 = cm.MODELS["AK80-9"]
DRIVES = CubeMarsDrivesConfig(host_id=0, joints=(
    JointDrive(node=10, gear_ratio=1.0, direction=1, zero_offset_turns=1.98),
    JointDrive(node=11, gear_ratio=2.0, direction=-1)))


def _reply(node: int, t: float, pos: float = 0.0, vel: float = 0.0, torque: float = 0.0,
           error: int = 0) -> can.Message:
    return cm.message(0, cm.pack_reply(node, pos, vel, torque, 35, error, AK80_9), timestamp=t)


def _command(node: int, t: float, data: bytes) -> can.Message:
    return cm.message(node, data, timestamp=t)


def test_replies_give_errors_by_name_and_the_joint_side() -> None:
    m = BusModel(drives=DRIVES)
    zero0 = 2 * math.pi * 1.98
    for n in (10, 11):
        m.feed(_command(n, 0.0, cm.ENTER_MOTOR_MODE), wall=0.0)
    m.feed(_reply(10, 0.002, pos=cm.wrap_position(zero0 + 0.2, 12.5), vel=1.0, torque=0.5),
           wall=0.002)
    m.feed(_reply(11, 0.002, pos=1.0, torque=0.25), wall=0.002)
    s = m.snapshot(0.002)
    assert [d.state for d in s.drives] == ["MOTOR_MODE"] * 2
    assert s.drives[1].position_rev == pytest.approx(1.0 / (2 * math.pi), abs=1e-4)
    # the first reply is past +12.5 rad already: taken as reported (no wrap seen yet)
    assert s.angle[0][-1] == pytest.approx(0.2 - 25.0, abs=1e-3)
    assert s.angle[1][-1] == pytest.approx(-0.5, abs=1e-3)
    assert s.torque_applied[0][-1] == pytest.approx(0.5, abs=0.01)
    assert s.torque_applied[1][-1] == pytest.approx(-0.5, abs=0.01)
    # a wrap between two replies is counted
    m.feed(_reply(10, 0.004, pos=12.4), wall=0.004)
    m.feed(_reply(10, 0.006, pos=-12.4), wall=0.006)
    assert m.snapshot(0.006).angle[0][-1] == pytest.approx(12.6 - zero0 - 25.0, abs=1e-3)
    m.feed(_reply(10, 0.008, error=1), wall=0.008)
    d = m.snapshot(0.008).drives[0]
    assert (d.state, d.errors, d.faulted) == ("MOTOR_MODE", "OVER_TEMPERATURE", True)
    m.feed(_command(10, 0.01, cm.EXIT_MOTOR_MODE), wall=0.01)
    m.feed(_reply(10, 0.012), wall=0.012)
    d = m.snapshot(0.012).drives[0]
    assert (d.state, d.errors, d.last_fault) == ("REST", "", "OVER_TEMPERATURE at 0.008 s")
    texts = [e.text for e in m.history]
    assert "AK 0 (id 10): MOTOR_MODE -> MOTOR_MODE (OVER_TEMPERATURE)" in texts
    assert "AK 0 (id 10): MOTOR_MODE -> REST (commanded)" in texts
    table = render.drives_table(m.snapshot(0.012)).plain
    assert "drive (cubemars)" in table and "last fault: OVER_TEMPERATURE at 0.008 s" in table


def test_commands_by_what_they_ask() -> None:
    m = BusModel(drives=DRIVES)
    tc = cm.TorqueCommand(AK80_9)
    frames = [(cm.ENTER_MOTOR_MODE, "enter motor mode"), (tc.data(-0.125), "torque -0.1275 N m"),
              (cm.pack_command(0.0, 0.0, 5.0, 0.5, 0.0, AK80_9),
               "torque +0.0044 N m, kp 5.01 kd 0.501"),
              (cm.SET_ZERO, "set zero"), (cm.EXIT_MOTOR_MODE, "exit motor mode")]
    for k, (data, seen) in enumerate(frames):
        m.feed(_command(11, 0.002 * k, data), wall=0.002 * k)
        assert m.snapshot(0.002 * k).drives[1].command == seen
    rows = {r.name: r for r in m.snapshot(0.01).streams}
    assert rows["cubemars1_command"].frames == 5
    # joint side: gear 2, direction -1
    assert m.snapshot(0.01).torque_cmd[1][1] == pytest.approx(0.25, abs=0.02)


def test_other_ids_and_bad_replies() -> None:
    m = BusModel(drives=DRIVES)
    m.feed(_reply(12, 0.0), wall=0.0)
    m.feed(cm.message(0, bytes(7), timestamp=0.0), wall=0.0)
    assert m.adapter.unparsed == 2
    assert [d.state for d in m.snapshot(0.0).drives] == ["-", "-"]
    m.feed(can.Message(arbitration_id=10, is_extended_id=True, data=bytes(8)), wall=0.0)
    assert m.other_ids == 1                          # a 29-bit id is not the drives'
    with pytest.raises(ValueError, match="needs the \\[drives\\] table"):
        BusModel(drives=CubeMarsDrivesConfig())
