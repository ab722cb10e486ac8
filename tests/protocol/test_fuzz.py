"""Fuzzing the receive path: random and mutated frames (random ids, DLC 0-8, flipped bits,
replayed counters, re-signed random payloads, extreme raw values).

Property: ``Receiver.decode`` returns a frame or raises ``FrameRejected``, nothing else;
an accepted frame has the DBC's DLC, a CRC equal to cantools' E2E helper, and only finite
in-range values and defined enum codes. The bulk (>= 100 000 frames) comes from a seeded
generator loop, the structure from hypothesis.
"""

from __future__ import annotations

import math
import random

import can
from cantools.autosar.end_to_end import compute_profile2_crc
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import can_protocol as cp
from can_protocol.frames import FIELDS

from .helpers import LAYOUTS, random_values

CFG = cp.BusConfig()
ROUTES = [(f, n, fid) for f, n, fid in cp.id_table(CFG)]
N_FRAMES = 120_000


def _check_accepted(value, msg) -> None:
    function, node = cp.split_frame_id(CFG, msg.arbitration_id)
    layout = LAYOUTS[function]
    assert type(value) is cp.FRAME_TYPES[function] and value.node == node
    assert len(msg.data) == layout.dlc
    assert compute_profile2_crc(bytes(msg.data), cp.data_id(function, node)) == msg.data[0]
    for (_, _, enum_cls), sig, v in zip(FIELDS[function], layout.signals, value[2:],
                                        strict=True):
        if sig.choices is not None:
            assert v in {code for code, _ in sig.choices}
            assert enum_cls is None or isinstance(v, enum_cls)
        else:
            assert math.isfinite(v) and sig.minimum <= v <= sig.maximum, (sig.name, v)


def _resign(function, node, data: bytearray) -> bytearray:
    if len(data) >= 2:
        data[0] = cp.e2e_crc(data, cp.data_id(function, node))
    return data


def _mutant(rng: random.Random, tx: cp.Sender, history: list) -> can.Message:
    kind = rng.randrange(8)
    function, node, fid = rng.choice(ROUTES)
    if kind == 0:  # anything at all
        ext = rng.random() < 0.1
        return can.Message(arbitration_id=rng.randrange(1 << (29 if ext else 11)),
                           is_extended_id=ext, data=rng.randbytes(rng.randrange(9)))
    if kind == 7 and history:  # replay an earlier frame (repeated / stale counter)
        old = rng.choice(history)
        return can.Message(arbitration_id=old.arbitration_id, data=old.data,
                           is_extended_id=False)
    good = tx.frame(cp.FRAME_TYPES[function](node, 0, *random_values(rng, function)))
    history.append(good)
    if len(history) > 64:
        history.pop(0)
    data = bytearray(good.data)
    if kind == 1:  # flip 1..3 bits
        for _ in range(rng.randint(1, 3)):
            bit = rng.randrange(8 * len(data))
            data[bit // 8] ^= 1 << (bit % 8)
    elif kind == 2:  # wrong DLC, CRC re-signed so only the DLC check can catch it
        n = rng.choice([k for k in range(9) if k != len(data)])
        data = _resign(function, node, (data + bytearray(rng.randbytes(8)))[:n])
    elif kind == 3:  # random payload with a valid CRC: range / enum / counter checks
        data = _resign(function, node, bytearray(rng.randbytes(len(data))))
    elif kind == 4:  # extreme raw values: all-ones / sign bit patterns, valid CRC
        fill = rng.choice([0x00, 0xFF, 0x80, 0x7F, 0x55])
        data = _resign(function, node, bytearray([data[0], data[1]] + [fill] * (len(data) - 2)))
    elif kind == 5:  # frame under a neighbouring id
        other = rng.choice(ROUTES)[2]
        return can.Message(arbitration_id=other, data=data, is_extended_id=False)
    # kind 6: the valid frame as sent
    return can.Message(arbitration_id=fid, data=data, is_extended_id=False)


def test_fuzz_seeded_bulk():
    rng = random.Random(20261214)
    tx, rx, history = cp.Sender(CFG, own_node=CFG.bench), cp.Receiver(CFG), []
    accepted = rejected = 0
    for _ in range(N_FRAMES):
        msg = _mutant(rng, tx, history)
        try:
            value = rx.decode(msg)
        except cp.FrameRejected as exc:
            assert isinstance(exc.reason, cp.RejectReason)
            rejected += 1
            continue
        _check_accepted(value, msg)
        accepted += 1
    total = accepted + rejected
    print(f"fuzz: {total} frames, {accepted} accepted, rejections "
          f"{ {r.value: n for r, n in rx.rejections.items()} }")
    assert total == N_FRAMES >= 100_000
    assert rx.accepted == accepted and sum(rx.rejections.values()) == rejected
    # every check was exercised, and plenty of frames got through to the oracle
    assert all(n > 0 for r, n in rx.rejections.items() if r is not cp.RejectReason.NOT_FINITE)
    assert accepted > N_FRAMES // 10


frames = st.builds(
    lambda fid, ext, rtr, data: can.Message(arbitration_id=fid, is_extended_id=ext,
                                            is_remote_frame=rtr, data=None if rtr else data,
                                            dlc=len(data)),
    st.integers(0, 0x7FF) | st.sampled_from([r[2] for r in ROUTES]),
    st.booleans(), st.booleans(), st.binary(min_size=0, max_size=8))


@settings(max_examples=500, derandomize=True, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(frames, min_size=1, max_size=20))
def test_fuzz_hypothesis_raw_frames(msgs):
    rx = cp.Receiver(CFG)
    for msg in msgs:
        try:
            value = rx.decode(msg)
        except cp.FrameRejected:
            continue
        _check_accepted(value, msg)


@settings(max_examples=800, derandomize=True, deadline=None, database=None)
@given(st.sampled_from(ROUTES), st.binary(min_size=8, max_size=8), st.integers(0, 15),
       st.lists(st.integers(0, 15), min_size=1, max_size=30))
def test_fuzz_hypothesis_resigned_payloads_and_counter_model(route, raw, first, steps):
    """Valid CRC, random payload bits, arbitrary counter sequence: the receiver's
    counter decisions equal a reference model and accepted values are in range."""
    function, node, fid = route
    rx = cp.Receiver(CFG)
    last = None
    counter = first
    for step in [0, *steps]:
        counter = (counter + step) & 0x0F
        data = bytearray(raw[: LAYOUTS[function].dlc])
        data[1] = (data[1] & 0xF0) | counter
        msg = can.Message(arbitration_id=fid, data=_resign(function, node, data),
                          is_extended_id=False)
        delta = None if last is None else (counter - last) & 0x0F
        try:
            value = rx.decode(msg)
        except cp.FrameRejected as exc:
            if delta == 0:
                assert exc.reason is cp.RejectReason.COUNTER_REPEAT
            elif delta is not None and delta > CFG.counter_max_delta:
                assert exc.reason is cp.RejectReason.COUNTER_JUMP
            else:
                assert exc.reason is cp.RejectReason.OUT_OF_RANGE
            if exc.reason is not cp.RejectReason.COUNTER_REPEAT:
                last = counter
            continue
        assert delta is None or 1 <= delta <= CFG.counter_max_delta
        last = counter
        _check_accepted(value, msg)


def _outcome(decode, msg):
    try:
        return ("ok", decode(msg))
    except cp.FrameRejected as exc:
        return ("rejected", exc.reason, exc.arbitration_id, exc.detail, exc.function, exc.node)


def test_stream_decoders_and_the_full_path_agree_on_mutants():
    """``Receiver.decode`` takes a frame that passes every check through the stream's
    generated decoder (counter included) and any other through the full path: frame by
    frame the same values, the same rejections and the same counter state as the full
    path alone, also with the counter tolerance changed on the way."""
    rng = random.Random(99)
    tx, history = cp.Sender(CFG, own_node=CFG.bench), []
    fast, full = cp.Receiver(CFG), cp.Receiver(CFG)
    for i in range(20_000):
        if i == 10_000:
            fast.max_delta = full.max_delta = 1
        if i % 5000 == 2500:
            fast.reset()
            full.reset()
        msg = _mutant(rng, tx, history)
        assert _outcome(fast.decode, msg) == _outcome(full._decode, msg)
    assert fast.rejections == full.rejections and fast.accepted == full.accepted
    assert fast._streams == full._streams
    assert fast.accepted > 2000 and sum(fast.rejections.values()) > 2000
