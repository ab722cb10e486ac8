"""AES-128-CMAC (RFC 4493) from ``cryptography``, truncated as SecOC sends it.

SecOC's data to authenticator is the data ID, the authentic payload and the full
freshness value (AUTOSAR CP SWS SecOC); here the data ID is 16 bits and the freshness
value 64 bits, both big-endian. The transmitted MAC is the leading ``bits`` bits of the
128-bit tag, as an unsigned integer.

>>> from can_protocol.secoc.keys import SecretKey
>>> engine = MacEngine(SecretKey(1, bytes.fromhex("2b7e151628aed2a6abf7158809cf4f3c")))
>>> engine.tag(b"").hex()
'bb1d6929e95937287fa37d129b756746'
"""

from __future__ import annotations

from cryptography.hazmat.primitives import cmac
from cryptography.hazmat.primitives.ciphers import algorithms

from can_protocol.secoc.keys import SecretKey

__all__ = ["MacEngine", "authenticator_input", "truncate"]


def authenticator_input(data_id: int, payload: bytes, fv: int) -> bytes:
    """SecOC's data to authenticator: data ID (16 bits) || payload || full FV (64 bits)."""
    return data_id.to_bytes(2, "big") + bytes(payload) + fv.to_bytes(8, "big")


def truncate(tag: bytes, bits: int) -> int:
    """The leading ``bits`` bits of ``tag`` as an unsigned integer."""
    nbytes = (bits + 7) // 8
    return int.from_bytes(tag[:nbytes], "big") >> (8 * nbytes - bits)


class MacEngine:
    """AES-128-CMAC under one key; the key schedule is set up once and copied per MAC."""

    __slots__ = ("_base", "key_id")

    def __init__(self, key: SecretKey) -> None:
        self.key_id = key.key_id
        self._base = cmac.CMAC(algorithms.AES(key.material()))

    def tag(self, data: bytes) -> bytes:
        """The full 128-bit CMAC of ``data``."""
        ctx = self._base.copy()
        ctx.update(data)
        return ctx.finalize()

    def mac(self, data: bytes, bits: int) -> int:
        """The leading ``bits`` bits of the CMAC of ``data``."""
        return truncate(self.tag(data), bits)

    def __repr__(self) -> str:
        return f"MacEngine(key_id={self.key_id})"
