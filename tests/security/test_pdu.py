"""Secured frames in-frame (classic profile 1, CAN FD) and as a separate cryptographic
PDU: round trip, forgery, replay, window, padding, and no state change on bad frames."""

from __future__ import annotations

import random

import pytest

from can_protocol.secoc import AuthStatus, HeldPdu, RxStream, TxStream, secured_length
from can_protocol.secoc.freshness import full_fv

DATA_ID = 0x81  # ArmCmd_Controller's frame id


def _pair(fd: bool = False, mac_bits: int = 24, fv_bits: int = 8, dlc: int = 2):
    tx = TxStream(DATA_ID, mac_bits, fv_bits, fd)
    rx = RxStream(DATA_ID, dlc, mac_bits, fv_bits, fd)
    tx.freshness.start_trip(5)
    rx.freshness.start_trip(5)
    return tx, rx


@pytest.mark.parametrize(("fd", "mac_bits", "dlc", "size"),
                         [(False, 24, 2, 6), (False, 24, 4, 8), (True, 64, 8, 20),
                          (True, 64, 2, 12)])
def test_round_trip_and_secured_length(engine, fd, mac_bits, dlc, size) -> None:
    tx, rx = _pair(fd, mac_bits, 8, dlc)
    assert secured_length(dlc, mac_bits, 8, fd) == size
    for k in range(300):  # across a wrap of the 8 FV bits
        payload = bytes(random.Random(k).randbytes(dlc))
        data = tx.secure(engine, payload)
        assert len(data) == size and data[:dlc] == payload
        result = rx.verify(engine, data)
        assert result.status is AuthStatus.OK and result.payload == payload
        assert result.fv == full_fv(5, k)


def test_the_trailer_is_fv_low_byte_then_leading_mac_bits(engine) -> None:
    from can_protocol.secoc import authenticator_input

    tx, _ = _pair()
    data = tx.secure(engine, b"\x10\x32")
    mac = engine.mac(authenticator_input(DATA_ID, b"\x10\x32", full_fv(5, 0)), 24)
    assert data == b"\x10\x32" + bytes((0,)) + mac.to_bytes(3, "big")


def test_a_changed_payload_or_mac_bit_is_a_bad_mac_and_changes_nothing(engine) -> None:
    tx, rx = _pair()
    data = bytearray(tx.secure(engine, b"\x01\x02"))
    for bit in range(8 * len(data)):
        if 16 <= bit < 24:
            continue  # the FV byte: another FV, checked below
        bad = bytearray(data)
        bad[bit // 8] ^= 1 << bit % 8
        assert rx.verify(engine, bytes(bad)).status is AuthStatus.BAD_MAC
    assert rx.freshness.latest == full_fv(5, 0) - 1  # nothing accepted
    assert rx.verify(engine, bytes(data)).status is AuthStatus.OK


def test_replay_is_stale_and_lost_frames_inside_the_window_are_fine(engine) -> None:
    tx, rx = _pair()
    frames = [tx.secure(engine, bytes((k, 0))) for k in range(40)]
    assert rx.verify(engine, frames[0]).status is AuthStatus.OK
    assert rx.verify(engine, frames[0]).status is AuthStatus.STALE     # at once
    assert rx.verify(engine, frames[10]).status is AuthStatus.OK       # 9 lost
    for old in (0, 5, 9, 10):
        assert rx.verify(engine, frames[old]).status is AuthStatus.STALE
    assert rx.verify(engine, frames[39]).status is AuthStatus.STALE    # 29 ahead: outside
    assert rx.verify(engine, frames[11]).status is AuthStatus.OK


def test_unauthenticated_before_sync_short_frames_and_padding(engine) -> None:
    tx, rx = _pair(fd=True, mac_bits=64, dlc=2)
    data = tx.secure(engine, b"\x01\x02")
    fresh = RxStream(DATA_ID, 2, 64, 8, fd=True)
    assert fresh.verify(engine, data).status is AuthStatus.UNAUTHENTICATED   # no sync
    assert rx.verify(None, data).status is AuthStatus.UNAUTHENTICATED       # no key
    assert rx.verify(engine, data[:2]).status is AuthStatus.UNAUTHENTICATED  # plain frame
    padded = bytearray(data)
    padded[-1] = 1
    assert rx.verify(engine, bytes(padded)).status is AuthStatus.UNAUTHENTICATED
    assert rx.verify(engine, data).status is AuthStatus.OK


def test_random_bytes_never_raise_and_are_never_accepted(engine) -> None:
    _, rx = _pair()
    rng = random.Random(3)
    for _ in range(5000):
        data = rng.randbytes(rng.randrange(0, 12))
        assert rx.verify(engine, data).status is not AuthStatus.OK


def test_a_separate_pdu_releases_only_the_verified_frame(engine) -> None:
    tx, rx = _pair(dlc=6)
    held = HeldPdu(rx, link=13)
    payload = b"\x11\x22\x33\x44\x55\x66"
    crypto = bytes((13,)) + tx.trailer(engine, payload)
    assert len(crypto) == 5
    assert held.hold(b"\x11\x22\x33\x44\x55\x00") is AuthStatus.PENDING   # a forged one
    assert held.release(engine, crypto).status is AuthStatus.BAD_MAC
    assert held.release(engine, crypto).status is AuthStatus.UNAUTHENTICATED  # none held
    held.hold(payload)
    result = held.release(engine, crypto)
    assert result.status is AuthStatus.OK and result.payload == payload


def test_frames_as_python_can_holds_them(engine) -> None:
    """``can.Message.data`` is a bytearray: verified the same, the payload returned as bytes."""
    tx, rx = _pair(fd=True, mac_bits=64, dlc=8)
    data = bytearray(tx.secure(engine, bytes(range(8))))
    result = rx.verify(engine, data)
    assert result.status is AuthStatus.OK and type(result.payload) is bytes
    assert result.payload == bytes(range(8))


def test_a_cryptographic_pdu_for_another_message_releases_nothing(engine) -> None:
    tx, rx = _pair(dlc=6)
    held = HeldPdu(rx, link=13)
    payload = bytes(6)
    trailer = tx.trailer(engine, payload)
    held.hold(payload)
    assert held.release(engine, bytes((14,)) + trailer).status is AuthStatus.UNAUTHENTICATED
    held.hold(payload)
    assert held.release(engine, bytes((13,)) + trailer).status is AuthStatus.OK
