"""The moteus drive adapter of the console fed frames built by ``can_protocol.moteus``
(no UI, no bus): modes and faults by name, the joint side, commands, 29-bit ids only."""

from __future__ import annotations

import math

import can
import pytest

import can_protocol.moteus as mo
from can_protocol.budget import fd_frame_time_s
from firmware_py.drives.moteus.config import MoteusDrivesConfig, MoteusJoint
from firmware_py.monitor import render
from firmware_py.monitor.model import BusModel

DRIVES = MoteusDrivesConfig(host_id=0, joints=(
    MoteusJoint(node=1, gear_ratio=9.0, direction=1, zero_offset_turns=0.25),
    MoteusJoint(node=3, gear_ratio=9.0, direction=-1)))
REPLY = [mo.arbitration_id(0, 1), mo.arbitration_id(0, 3)]
COMMAND = [mo.arbitration_id(1, 0, reply=True), mo.arbitration_id(3, 0, reply=True)]


def _reply(j: int, t: float, mode: int, pos: float = 0.0, vel: float = 0.0,
           torque: float = 0.0, fault: int = 0) -> can.Message:
    return mo.message(REPLY[j], mo.reply_data(mo.State(mode, pos, vel, torque, fault)),
                      timestamp=t)


def test_reply_names_mode_and_fault_and_gives_the_joint_side() -> None:
    m = BusModel(drives=DRIVES)
    m.feed(_reply(0, 0.0, mo.Mode.POSITION, pos=0.25 + 9.0, vel=1.5, torque=0.1), wall=0.0)
    m.feed(_reply(1, 0.0, mo.Mode.POSITION, pos=-4.5, torque=0.05), wall=0.0)
    s = m.snapshot(0.0)
    assert [d.state for d in s.drives] == ["POSITION", "POSITION"]
    assert s.drives[0].position_rev == 9.25 and s.drives[0].velocity_rev_s == 1.5
    # one joint turn is 9 motor turns past the zero offset; direction -1 flips sign
    assert s.angle[0][-1] == pytest.approx(2.0 * math.pi)
    assert s.angle[1][-1] == pytest.approx(math.pi)
    assert s.torque_applied[0][-1] == pytest.approx(0.9)
    assert s.torque_applied[1][-1] == pytest.approx(-0.45)
    m.feed(_reply(0, 0.01, mo.Mode.FAULT, fault=38), wall=0.01)
    m.feed(_reply(1, 0.01, mo.Mode.TIMEOUT), wall=0.01)
    bad, late = m.snapshot(0.01).drives
    assert (bad.state, bad.errors, bad.faulted) == ("FAULT", "OVER_TEMPERATURE", True)
    assert (late.state, late.errors, late.faulted) == ("TIMEOUT", "watchdog timeout", True)
    m.feed(_reply(0, 0.02, mo.Mode.STOPPED), wall=0.02)
    d = m.snapshot(0.02).drives[0]
    assert (d.state, d.errors, d.last_fault) == ("STOPPED", "", "OVER_TEMPERATURE at 0.010 s")
    assert [e.text for e in m.history][-3:] == [
        "servo 0 (id 1): POSITION -> FAULT (OVER_TEMPERATURE)",
        "servo 1 (id 3): POSITION -> TIMEOUT (watchdog timeout)",
        "servo 0 (id 1): FAULT -> STOPPED"]
    table = render.drives_table(m.snapshot(0.02)).plain
    assert "last fault: OVER_TEMPERATURE at 0.010 s" in table and "fault: watchdog" in table


def test_commands_by_what_they_ask() -> None:
    m = BusModel(drives=DRIVES)
    tc = mo.TorqueCommand(0.28, 0.05)
    frames = [(mo.QUERY, "query"), (mo.STOP, "stop"), (tc.data(-0.125), "torque -0.1250 N m"),
              (mo.write_block(mo.WRITE, mo.INT8, mo.Register.MODE, [mo.Mode.BRAKE]),
               "mode BRAKE")]
    for k, (data, seen) in enumerate(frames):
        m.feed(mo.message(COMMAND[0], data, timestamp=0.002 * k), wall=0.002 * k)
        assert m.snapshot(0.002 * k).drives[0].command == seen
    rows = {r.name: r for r in m.snapshot(0.01).streams}
    assert rows["moteus0_command"].frames == 4
    # joint side: gear 9, direction +1; no feed-forward torque is 0 on the plot
    assert m.snapshot(0.01).torque_cmd[0] == (0.0, 0.0, pytest.approx(-1.125), 0.0)


def test_only_29_bit_frames_are_the_servos() -> None:
    m = BusModel(drives=DRIVES)
    same_number = can.Message(arbitration_id=REPLY[0], is_extended_id=False,
                              data=bytes(8), timestamp=0.0)
    m.feed(same_number, wall=0.0)
    assert m.snapshot(0.0).drives[0].state == "-"
    assert m.other_ids == 1                          # nor is it the contract's
    m.feed(mo.message(mo.arbitration_id(0, 9), mo.QUERY, timestamp=0.0), wall=0.0)
    assert m.other_ids == 2                          # another servo's id: not in [drives]
    m.feed(mo.message(REPLY[0], b"\x50" * 12, timestamp=0.0), wall=0.0)
    assert m.adapter.unparsed == 1                   # no query registers in the reply


def test_fd_frames_count_at_their_fd_duration() -> None:
    m = BusModel(drives=DRIVES, bitrate=1e6, data_bitrate=5e6)
    msg = _reply(0, 0.0, mo.Mode.POSITION)
    m.feed(msg, wall=0.0)
    bits = round(fd_frame_time_s(len(msg.data), 1e6, 5e6) * 1e6) + 20
    assert m.snapshot(0.0).busload == pytest.approx(bits / 1e6)


def test_the_moteus_panel_needs_the_drives_table() -> None:
    with pytest.raises(ValueError, match="needs the \\[drives\\] table"):
        BusModel(drives=MoteusDrivesConfig())
