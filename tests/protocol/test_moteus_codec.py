"""The project's moteus codec (``can_protocol.moteus``) against the PyPI ``moteus`` package,
bit for bit: ids, block headers, every resolution and scaling, the parser, the profile's
torque command, query and reply."""

from __future__ import annotations

import io
import math

import moteus
import moteus.multiplex as mp
import moteus.protocol
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from moteus.transport import Transport

import can_protocol.moteus as mo

SCALED = sorted(mo.SCALES)
finite = st.floats(allow_nan=False, allow_infinity=False, width=64, min_value=-1e12,
                   max_value=1e12)
any_float = st.one_of(finite, st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -0.0]))


def _package_value(value: float, register: int, resolution: int) -> bytes:
    scale = (*mo.SCALES[register], 1.0)[resolution]
    return mp.TYPES[resolution].pack(mp.saturate(value, resolution, scale))


def _same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b


@settings(max_examples=400, deadline=None)
@given(register=st.sampled_from(SCALED), resolution=st.integers(0, 3), value=any_float)
def test_scaled_value_bytes_match_the_package(register, resolution, value):
    ours = mo.write_block(mo.WRITE, resolution, register, [value])
    header = mo.block_header(mo.WRITE, resolution, register, 1)
    assert ours == header + _package_value(value, register, resolution)
    # and the package's parser reads it back as ours does
    (sub,) = mo.parse(ours)
    theirs = moteus.parse_registers(ours).command[register]
    assert _same(sub.value, theirs)


@settings(max_examples=300, deadline=None)
@given(base=st.sampled_from([0x00, 0x10, 0x20]), resolution=st.integers(0, 3),
       start=st.integers(0, 5000), count=st.integers(1, 40))
def test_block_headers_match_the_package_combiner(base, resolution, start, count):
    buf = io.BytesIO()
    writer = mp.WriteFrame(buf)
    combiner = mp.WriteCombiner(writer, base, start, [resolution] * count)
    combiner.maybe_write()
    assert mo.block_header(base, resolution, start, count) == buf.getvalue()


# runs of consecutive scaled registers: a block stays within one
_RUNS = [(0x001, 4), (0x00D, 2), (0x020, 8)]


@st.composite
def _scaled_block(draw):
    first, length = draw(st.sampled_from(_RUNS))
    offset = draw(st.integers(0, length - 1))
    values = draw(st.lists(any_float, min_size=1, max_size=length - offset))
    return (draw(st.sampled_from([mo.WRITE, mo.REPLY, mo.READ])), draw(st.integers(0, 3)),
            first + offset, values)


# plain integer registers (mode, fault, one the project does not know) hold integers
_plain_block = st.tuples(st.sampled_from([mo.WRITE, mo.REPLY, mo.READ]), st.integers(0, 3),
                         st.sampled_from([0x000, 0x00F, 0x130]),
                         st.lists(st.integers(-128, 127), min_size=1, max_size=1))


@settings(max_examples=300, deadline=None)
@given(st.lists(st.one_of(_scaled_block(), _plain_block), min_size=1, max_size=4), st.booleans())
def test_parser_agrees_with_the_package(blocks, padded):
    data = b"".join(mo.read_block(r, s, len(v)) if k == mo.READ else mo.write_block(k, r, s, v)
                    for k, r, s, v in blocks)
    if padded and len(data) <= 64:
        data = mo.pad_fd(data)
    ours = mo.parse(data)
    theirs = moteus.parse_registers(data)
    assert [(s.register, s.resolution) for s in ours if s.kind == mo.READ] == theirs.query
    for kind, table in ((mo.WRITE, theirs.command), (mo.REPLY, theirs.response)):
        got = {}
        for s in ours:
            if s.kind == kind:
                got[s.register] = s.value
        assert got.keys() == table.keys()
        assert all(_same(got[r], table[r]) for r in got)


def test_error_subframes_and_unknown_commands():
    data = bytes([mo.READ_ERROR]) + mo.varuint(0x130) + mo.varuint(2) + bytes([0x50, 0x50])
    assert mo.parse(data) == [mo.Subframe(mo.READ_ERROR, 0x130, mo.INT8, 2)]
    assert moteus.parse_registers(data).errors == [(0x130, 2)]
    assert mo.parse(b"\x40\x01\x02") == []             # a stream subframe ends the frame
    with pytest.raises(ValueError):
        mo.parse(b"\x2f\x01\x00\x00")                   # a block past the end


@settings(max_examples=200, deadline=None)
@given(dest=st.integers(0, 127), source=st.integers(0, 127), reply=st.booleans(),
       prefix=st.integers(0, 0x1FFF))
def test_ids_match_the_package_transport(dest, source, reply, prefix):
    cmd = moteus.Command()
    cmd.destination, cmd.source, cmd.reply_required, cmd.can_prefix = dest, source, reply, prefix
    cmd.data = b""

    class _T:
        def _make_canid(self, d):
            return d

    frame = Transport._command_to_frame(_T(), cmd)
    ours = mo.arbitration_id(dest, source, reply=reply, prefix=prefix)
    assert frame.arbitration_id == ours
    assert mo.split_id(ours) == (prefix, source, dest, reply)


def _package_controller(servo: int = 1) -> moteus.Controller:
    pr = moteus.PositionResolution()
    pr.kp_scale = pr.kd_scale = mp.INT8
    qr = moteus.QueryResolution()
    qr.voltage = qr.temperature = mp.IGNORE
    return moteus.Controller(servo, position_resolution=pr, query_resolution=qr)


@settings(max_examples=300, deadline=None)
@given(torque=any_float, limit=st.floats(0.01, 50.0), timeout=st.floats(0.001, 10.0))
def test_torque_command_is_the_package_make_position(torque, limit, timeout):
    ours = mo.TorqueCommand(limit, timeout).data(torque)
    theirs = _package_controller().make_position(
        feedforward_torque=torque, kp_scale=0.0, kd_scale=0.0, maximum_torque=limit,
        watchdog_timeout=timeout, query=True).data
    assert len(ours) in mo.FD_LENGTHS
    assert ours == theirs + b"\x50" * (len(ours) - len(theirs))
    parsed = moteus.parse_registers(ours)
    assert parsed.command[moteus.Register.MODE] == moteus.Mode.POSITION
    assert parsed.command[moteus.Register.COMMAND_KP_SCALE] == 0.0
    assert parsed.command[moteus.Register.COMMAND_KD_SCALE] == 0.0


def test_query_and_stop_are_the_package_frames():
    ctl = _package_controller()
    assert mo.QUERY == ctl.make_query().data
    assert mo.STOP == ctl.make_stop().data
    assert mo.STOP + mo.QUERY == ctl.make_stop(query=True).data


@settings(max_examples=300, deadline=None)
@given(mode=st.integers(0, 15), fault=st.integers(0, 127), pos=finite, vel=finite, tq=finite)
def test_reply_is_read_by_the_package(mode, fault, pos, vel, tq):
    state = mo.State(mode, pos, vel, tq, fault)
    data = mo.pad_fd(mo.reply_data(state))
    values = moteus.protocol.parse_reply(data)
    f32 = [mp.TYPES[mp.F32].unpack(mp.TYPES[mp.F32].pack(x))[0] for x in (pos, vel, tq)]
    assert values[moteus.Register.MODE] == mode
    assert values[moteus.Register.FAULT] == fault
    assert [values[moteus.Register.POSITION], values[moteus.Register.VELOCITY],
            values[moteus.Register.TORQUE]] == f32
    assert mo.parse_state(data) == mo.State(mode, *f32, fault)


def test_parse_state_reads_other_layouts_through_the_parser():
    data = (mo.write_block(mo.REPLY, mo.INT16, 0x001, [1.25, -2.5, 0.5])
            + mo.write_block(mo.REPLY, mo.INT8, 0x000, [10])
            + mo.write_block(mo.REPLY, mo.INT8, 0x00F, [0]))
    assert mo.parse_state(data) == mo.State(10, 1.25, -2.5, 0.5, 0)
    assert mo.parse_state(mo.write_block(mo.REPLY, mo.INT8, 0x000, [10])) is None


@settings(max_examples=300, deadline=None)
@given(torque=any_float, limit=st.floats(0.01, 50.0), timeout=st.floats(0.001, 10.0))
def test_torque_command_unpacked_directly_is_what_the_parser_reads(torque, limit, timeout):
    data = mo.TorqueCommand(limit, timeout).data(torque)
    regs = {s.register: s.value for s in mo.parse(data) if s.kind == mo.WRITE}
    got = mo.parse_torque_command(bytearray(data))
    assert got is not None
    want = (regs[mo.Register.COMMAND_FEEDFORWARD_TORQUE],
            regs[mo.Register.COMMAND_POSITION_MAX_TORQUE], regs[mo.Register.COMMAND_TIMEOUT])
    # NaN compares unequal: compare the float32 bits
    assert [mp.TYPES[mp.F32].pack(x) for x in got] == [mp.TYPES[mp.F32].pack(x) for x in want]


def test_other_layouts_are_not_taken_for_a_torque_command():
    data = mo.TorqueCommand(0.28, 0.05).data(0.1)
    assert mo.parse_torque_command(mo.pad_fd(mo.QUERY)) is None
    assert mo.parse_torque_command(data[:-1]) is None             # unpadded
    assert mo.parse_torque_command(data[:-1] + b"\x51") is None   # another command byte
    kp = data.index(bytes((0x02, 0x23))) + 2
    assert mo.parse_torque_command(data[:kp] + b"\x01" + data[kp + 1:]) is None  # kp 1/127
    mode = data[:2] + bytes((0x00,)) + data[3:]                   # mode 0, not 10
    assert mo.parse_torque_command(mode) is None


@settings(max_examples=300, deadline=None)
@given(mode=st.integers(0, 15), fault=st.integers(0, 127), pos=finite, vel=finite, tq=finite)
def test_reply_data_is_the_reply_blocks_of_the_query(mode, fault, pos, vel, tq):
    blocks = (mo.write_block(mo.REPLY, mo.INT8, mo.Register.MODE, [mode])
              + mo.write_block(mo.REPLY, mo.F32, mo.Register.POSITION, [pos, vel, tq])
              + mo.write_block(mo.REPLY, mo.INT8, mo.Register.FAULT, [fault]))
    assert mo.reply_data(mo.State(mode, pos, vel, tq, fault)) == blocks
