"""AES-128-CMAC against RFC 4493's test vectors; truncation and the data to authenticator."""

from __future__ import annotations

import pytest

from can_protocol.secoc import MacEngine, SecretKey, authenticator_input, truncate

RFC_KEY = bytes.fromhex("2b7e151628aed2a6abf7158809cf4f3c")
RFC_MSG = bytes.fromhex(
    "6bc1bee22e409f96e93d7e117393172a" "ae2d8a571e03ac9c9eb76fac45af8e51"
    "30c81c46a35ce411e5fbc1191a0a52ef" "f69f2445df4f9b17ad2b417be66c3710")

# RFC 4493 section 4: examples 1-4 (lengths 0, 16, 40, 64)
VECTORS = [(0, "bb1d6929e95937287fa37d129b756746"),
           (16, "070a16b46b4d4144f79bdd9dd04a287c"),
           (40, "dfa66747de9ae63030ca32611497c827"),
           (64, "51f0bebf7e3b9d92fc49741779363cfe")]


@pytest.mark.parametrize(("length", "tag"), VECTORS, ids=lambda v: str(v))
def test_rfc4493_vectors(length: int, tag: str) -> None:
    engine = MacEngine(SecretKey(1, RFC_KEY))
    assert engine.tag(RFC_MSG[:length]).hex() == tag
    assert engine.tag(RFC_MSG[:length]).hex() == tag  # the copied context is reusable


def test_truncation_takes_the_leading_bits() -> None:
    tag = bytes.fromhex("070a16b46b4d4144f79bdd9dd04a287c")
    assert truncate(tag, 24) == 0x070A16
    assert truncate(tag, 28) == 0x070A16B
    assert truncate(tag, 64) == 0x070A16B46B4D4144
    engine = MacEngine(SecretKey(1, RFC_KEY))
    assert engine.mac(RFC_MSG[:16], 24) == 0x070A16


def test_data_to_authenticator_is_data_id_payload_full_fv() -> None:
    data = authenticator_input(0x0081, b"\x12\x34", 0x0000_0300_0000_0005)
    assert data == bytes.fromhex("0081" "1234" "0000030000000005")


def test_a_different_key_gives_a_different_mac() -> None:
    a = MacEngine(SecretKey(1, RFC_KEY))
    b = MacEngine(SecretKey(1, bytes(16)))
    assert a.tag(b"x") != b.tag(b"x")
