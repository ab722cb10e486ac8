"""The precomputed paths of the generated codecs are exact: value tables (every raw
bit pattern of every table-decoded signal against cantools' conversion and the DBC
range), the folded CRC tables against cantools' E2E helper, the range edges through
the full decoder, the DLC / type rejection and the fault-injection encoder."""

from __future__ import annotations

import random

import pytest
from cantools.autosar.end_to_end import compute_profile2_crc

import can_protocol as cp
from can_protocol.codecs import CODECS
from can_protocol.codegen_expr import TABLE_BITS, value_table
from can_protocol.e2e import crc_byte_table, crc_head_table, crc_word_table
from can_protocol.frames import FIELDS

from .helpers import LAYOUTS

CFG = cp.BusConfig()
NODES = {f: n for f, n, _ in cp.id_table(CFG)}


def _message(db, function):
    return db.get_message_by_frame_id(cp.frame_id(CFG, function, NODES[function]))


def _accepts(sig, choices, value) -> bool:
    """The DBC's own rule: in range, and a defined code if the signal has a table."""
    return sig.minimum <= value <= sig.maximum and (not choices or value in choices)


def _table_signals():
    seen = set()
    for function, layout in LAYOUTS.items():
        for (_, name, enum_cls), sig in zip(FIELDS[function], layout.signals, strict=True):
            key = (sig.length, sig.signed, sig.scale, sig.offset, sig.minimum, sig.maximum,
                   sig.choices, enum_cls)
            if sig.length <= TABLE_BITS and key not in seen:
                seen.add(key)
                yield pytest.param(function, name, id=f"{function.name}.{name}")


@pytest.mark.parametrize(("function", "name"), list(_table_signals()))
def test_value_table_is_exact_for_every_raw_pattern(db, function, name):
    """Each entry is cantools' physical value (same float, same type) when the DBC
    accepts it and None when it does not: the table is the range check, precomputed."""
    msg = _message(db, function)
    dbc_sig = msg.get_signal_by_name(name)
    index = [s for _, s, _ in FIELDS[function]].index(name)
    sig = LAYOUTS[function].signals[index]
    enum_cls = FIELDS[function][index][2]
    members = None if sig.choices is None else {
        c: (enum_cls(c) if enum_cls is not None else c) for c, _ in sig.choices}
    table = value_table(sig, members)
    n = 1 << sig.length
    assert len(table) == n
    choices = {int(k) for k in dbc_sig.choices} if dbc_sig.choices else None
    accepted = 0
    for bits in range(n):
        raw = bits - n if sig.signed and bits >= n >> 1 else bits
        theirs = dbc_sig.conversion.raw_to_scaled(raw, decode_choices=False)
        entry = table[bits]
        if _accepts(dbc_sig, choices, theirs):
            accepted += 1
            assert entry == theirs and type(entry) is type(theirs) or (
                members is not None and entry is members[raw]), (bits, entry, theirs)
        else:
            assert entry is None, (bits, entry, theirs)
    assert 0 < accepted <= n


def _edge_raws(sig) -> set[int]:
    """Raw values around both range ends, zero, and the extremes of the bit width."""
    lo_raw = round((sig.minimum - sig.offset) / sig.scale)
    hi_raw = round((sig.maximum - sig.offset) / sig.scale)
    span = (-(1 << (sig.length - 1)), (1 << (sig.length - 1)) - 1) if sig.signed else (
        0, (1 << sig.length) - 1)
    out = {span[0], span[1], 0, -1 if sig.signed else 1}
    for end in (lo_raw, hi_raw):
        out.update(range(end - 2, end + 3))
    return {r for r in out if span[0] <= r <= span[1]}


@pytest.mark.parametrize("function", list(cp.Function), ids=lambda f: f.name)
def test_range_edges_through_the_decoder(db, function):
    """Every signal at and around its range ends, the other signals at a valid value,
    a valid CRC: the decoder accepts exactly what cantools decodes inside the range."""
    msg = _message(db, function)
    node = NODES[function]
    did = cp.data_id(function, node)
    base = {s.name: (min(int(k) for k in s.choices) if s.choices else 0)
            for s in msg.signals}
    for sig in LAYOUTS[function].signals:
        dbc_sig = msg.get_signal_by_name(sig.name)
        choices = {int(k) for k in dbc_sig.choices} if dbc_sig.choices else None
        for raw in sorted(_edge_raws(sig)):
            data = bytearray(msg.encode({**base, sig.name: raw}, scaling=False,
                                        strict=False))
            data[0] = compute_profile2_crc(bytes(data), did)
            theirs = msg.decode(bytes(data), decode_choices=False)[sig.name]
            try:
                value = CODECS[function].decode(node, bytes(data))
            except cp.FrameRejected as exc:
                assert exc.reason is cp.RejectReason.OUT_OF_RANGE
                assert exc.detail.startswith(f"{sig.name}=")
                assert not _accepts(dbc_sig, choices, theirs), (sig.name, raw, theirs)
                continue
            assert _accepts(dbc_sig, choices, theirs), (sig.name, raw, theirs)
            field = [s for _, s, _ in FIELDS[function]].index(sig.name)
            assert value[2 + field] == theirs


def test_folded_crc_tables_equal_cantools_helper():
    """crc_head_table (init, byte 1, data ID) xor the per-position byte/word tables is
    the profile-2 CRC of cantools, for every length, function and node nibble."""
    rng = random.Random(7)
    for n in range(2, 9):
        for function in cp.Function:
            for node in range(64):
                payload = rng.randbytes(n)
                crc = crc_head_table(n, int(function))[node & 15][payload[1]]
                i = 2
                while i + 1 <= n - 1:
                    crc ^= crc_word_table(n - i - 1)[payload[i] | payload[i + 1] << 8]
                    i += 2
                if i == n - 1:
                    crc ^= crc_byte_table(n - i)[payload[i]]
                assert crc == compute_profile2_crc(payload, cp.data_id(function, node))


@pytest.mark.parametrize("function", list(cp.Function), ids=lambda f: f.name)
def test_dlc_and_payload_types(function):
    codec = CODECS[function]
    node = NODES[function]
    good = cp.encode_payload(cp.FRAME_TYPES[function](node, 5, *_valid_values(function)))
    value = codec.decode(node, good)
    assert codec.decode(node, bytearray(good)) == value == codec.decode(node, memoryview(good))
    for n in range(10):
        if n != codec.dlc:
            with pytest.raises(cp.FrameRejected) as info:
                codec.decode(node, (good * 2)[:n])
            assert info.value.reason is cp.RejectReason.DLC
    for bad in (None, "x" * codec.dlc, 12345, list(good)):
        with pytest.raises(cp.FrameRejected) as info:
            codec.decode(node, bad)
        assert info.value.reason is cp.RejectReason.DLC


def _valid_values(function) -> tuple:
    out = []
    for sig in LAYOUTS[function].signals:
        if sig.choices is not None:
            out.append(sig.choices[-1][0])
        else:
            out.append(sig.maximum if sig.scale == 1 else sig.minimum / 3)
    return tuple(out)


def test_data_id_uses_the_low_node_nibble_for_any_node():
    """The data ID takes ``node & 15`` (also for node ids outside 0..63, whose row
    the codec finds by ``node & 15`` rather than by the node id):
    nodes equal in the low 4 bits share it, nodes differing in any of them do not."""
    for node in [*range(64), 66, 2 + 16 * 100]:
        data = cp.encode_encoder(node, 0.25, -1.0, 3)
        assert data[0] == compute_profile2_crc(data, cp.data_id(cp.Function.ENCODER, node))
        assert cp.decode_encoder(node + 16, data) == cp.Encoder(node + 16, 3, 0.25, -1.0)
        for bit in range(4):
            with pytest.raises(cp.FrameRejected) as info:
                cp.decode_encoder(node ^ 1 << bit, data)
            assert info.value.reason is cp.RejectReason.CRC


@pytest.mark.parametrize("function", list(cp.Function), ids=lambda f: f.name)
def test_fault_injection_encoder_clips_like_cantools(db, function):
    """check=False: values far outside the range are rounded and clipped to the raw bit
    width, and the bytes equal cantools' encoding of those raw values."""
    msg = _message(db, function)
    node = NODES[function]
    rng = random.Random(int(function))
    for _ in range(200):
        counter = rng.randrange(16)
        values, raws = [], {}
        for sig in LAYOUTS[function].signals:
            lo, hi = (-(1 << (sig.length - 1)), (1 << (sig.length - 1)) - 1) if sig.signed \
                else (0, (1 << sig.length) - 1)
            raw = rng.randint(3 * lo - 5, 3 * hi + 5)
            value = raw if sig.scale == 1 and sig.offset == 0 else raw * sig.scale + sig.offset
            values.append(value)
            expect = round(value) if sig.scale == 1 else round((value - sig.offset) / sig.scale)
            raws[sig.name] = min(max(expect, lo), hi)
        ours = CODECS[function].encode(node, counter, *values, check=False)
        theirs = bytearray(msg.encode({"E2E_CRC": 0, "E2E_Counter": counter, **raws},
                                      scaling=False, strict=False))
        theirs[0] = compute_profile2_crc(bytes(theirs), cp.data_id(function, node))
        assert ours == bytes(theirs), (values, raws)


@pytest.mark.parametrize("function", list(cp.Function), ids=lambda f: f.name)
def test_every_value_of_byte_one(db, function):
    """Byte 1 (counter and a 4-bit field, decoded by one 256-entry lookup each) for all
    256 values with a valid CRC: counter and field equal cantools', undefined codes are
    rejected."""
    msg = _message(db, function)
    node = NODES[function]
    good = bytearray(cp.encode_payload(cp.FRAME_TYPES[function](node, 0,
                                                                *_valid_values(function))))
    for b1 in range(256):
        data = bytearray(good)
        data[1] = b1
        data[0] = compute_profile2_crc(bytes(data), cp.data_id(function, node))
        theirs = msg.decode(bytes(data), decode_choices=False)
        try:
            value = CODECS[function].decode(node, bytes(data))
        except cp.FrameRejected as exc:
            assert exc.reason is cp.RejectReason.OUT_OF_RANGE
            name = exc.detail.split("=")[0]
            sig = msg.get_signal_by_name(name)
            assert sig.start == 12 and int(theirs[name]) not in sig.choices
            continue
        assert value.counter == theirs["E2E_Counter"] == b1 & 15
        for (_, name, _), v in zip(FIELDS[function], value[2:], strict=True):
            assert v == theirs[name]
