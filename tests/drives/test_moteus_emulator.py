"""The moteus emulator on its own: ids and broadcast, the subframe parser, error
subframes, replies only when asked (FD padded with 0x50, classic to classic requests),
the mode sequence, the latched modes and the watchdog; replies read by the moteus
package."""

from __future__ import annotations

import can
import moteus
import moteus.protocol

import can_protocol.moteus as mo
from hil_bench.emulator.factory import make_emulator
from tests.drives.helpers import moteus_scenario

R = moteus.Register


def _emu(changes=None):
    return make_emulator(moteus_scenario(changes), noise=False)


def _frame(dest: int, data: bytes, *, reply: bool = True, fd: bool = True, source: int = 0,
           prefix: int = 0) -> can.Message:
    fid = mo.arbitration_id(dest, source, reply=reply, prefix=prefix)
    return mo.message(fid, data, fd=fd)


def _replies(emu, now=0.002):
    return [m for m in emu.advance(now) if m.is_extended_id]


def test_query_is_answered_only_with_the_reply_bit():
    emu = _emu()
    emu.handle(_frame(1, mo.QUERY, reply=False), 0.0)
    assert _replies(emu) == []
    emu.handle(_frame(1, mo.QUERY), 0.002)
    (r,) = _replies(emu, 0.004)
    assert r.arbitration_id == 0x0100 and r.is_fd and r.bitrate_switch
    assert r.dlc == len(r.data) == 20
    values = moteus.protocol.parse_reply(bytes(r.data))
    assert values[R.MODE] == moteus.Mode.STOPPED
    assert values[R.POSITION] == round(0.3125 * 16384) / 16384


def test_broadcast_and_prefix_and_requester():
    emu = _emu()
    emu.handle(_frame(mo.BROADCAST, mo.QUERY, source=5), 0.0)
    ids = sorted(m.arbitration_id for m in _replies(emu))
    assert ids == [0x0105, 0x0305]               # both servos, to the requester 5
    emu.handle(_frame(1, mo.QUERY, prefix=7), 0.002)
    assert _replies(emu, 0.004) == []            # another prefix is not theirs


def test_classic_request_gets_a_classic_reply_when_it_fits():
    emu = _emu()
    emu.handle(_frame(1, mo.read_block(mo.INT8, R.MODE, 1), fd=False), 0.0)
    (r,) = _replies(emu)
    assert not r.is_fd and bytes(r.data) == bytes([0x21, 0x00, 0x00])
    emu.handle(_frame(1, mo.QUERY, fd=False), 0.002)
    (r,) = _replies(emu, 0.004)
    assert r.is_fd                                # 20 bytes do not fit a classic frame


def test_unknown_registers_get_error_subframes_and_long_counts_parse():
    emu = _emu()
    data = (mo.read_block(mo.INT16, R.POSITION, 3) + mo.read_block(mo.INT8, 0x130, 1)
            + mo.write_block(mo.WRITE, mo.INT8, 0x140, [1]))
    emu.handle(_frame(1, data), 0.0)
    (r,) = _replies(emu)
    parsed = moteus.parse_registers(bytes(r.data))
    assert sorted(parsed.response) == [R.POSITION, R.VELOCITY, R.TORQUE]
    assert parsed.errors == [(0x130, 1), (0x140, 1)]
    assert len(r.data) in mo.FD_LENGTHS
    # a count byte instead of the low bits (0x1C 0x04: read 4 f32 registers)
    emu.handle(_frame(1, bytes([0x1C, 0x04, 0x00])), 0.002)
    (r,) = _replies(emu, 0.004)
    assert sorted(moteus.parse_registers(bytes(r.data)).response) == [0, 1, 2, 3]


def test_mode_sequence_watchdog_and_latched_modes():
    emu = _emu({"moteus_emulator": {"prepare_s": 0.004}})
    sv = emu.drives.by_node[1]
    cmd = mo.TorqueCommand(0.28, 0.05).data(0.1)
    emu.handle(_frame(1, cmd), 0.0)
    assert sv.mode == mo.Mode.ENABLING
    emu.advance(0.002)
    assert sv.mode == mo.Mode.ENABLING
    emu.advance(0.006)
    assert sv.mode == mo.Mode.POSITION
    assert sv.ff_torque == moteus.parse_registers(cmd).command[R.COMMAND_FEEDFORWARD_TORQUE]
    assert sv.timeout == moteus.parse_registers(cmd).command[R.COMMAND_TIMEOUT]
    emu.advance(0.1)                              # no command for longer than 50 ms
    assert sv.mode == mo.Mode.TIMEOUT
    assert abs(sv.tripped_at - (0.0 + sv.timeout)) < 1e-9
    emu.handle(_frame(1, cmd), 0.1)
    assert sv.mode == mo.Mode.TIMEOUT             # a command does not leave it
    emu.handle(_frame(1, mo.STOP), 0.1)
    assert sv.mode == mo.Mode.STOPPED
    sv.set_fault(33, 0.1)
    emu.handle(_frame(1, mo.QUERY), 0.1)
    *_, r = _replies(emu, 0.102)              # (after the answer to the ignored command)
    values = moteus.protocol.parse_reply(bytes(r.data))
    assert values[R.MODE] == moteus.Mode.FAULT and values[R.FAULT] == 33


def test_torque_limit_of_the_servo_and_of_the_command():
    emu = _emu({"moteus_emulator": {"current_lag_s": 0.0}})
    sv = emu.drives.by_node[1]
    emu.handle(_frame(1, mo.TorqueCommand(0.1, 0.05).data(5.0)), 0.0)
    assert abs(sv.step(0.001, 0.001) - 9.0 * 0.1) < 1e-7   # the command's maximum torque
    emu.handle(_frame(1, mo.TorqueCommand(5.0, 0.05).data(5.0)), 0.001)
    assert abs(sv.step(0.002, 0.001) - 9.0 * 0.3) < 1e-12   # the servo's own 0.3 N m
