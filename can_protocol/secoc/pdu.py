"""Secured frames: the authentic payload with a truncated FV and a truncated MAC.

In-frame (``InFrame``; SecOC profile 1 on classic CAN: 8-bit FV, 24-bit MAC): the
secured payload is ``payload || FV low bits || MAC`` (big-endian, whole bytes), on CAN FD
padded with zeros to the next FD data length. A separate cryptographic PDU
(``Separate``, the ``AuthPdu`` frame) carries ``link || FV low bits || MAC`` for the
frame just before it, which the receiver holds until then (:class:`HeldPdu`).

Receivers never raise on what they receive: every outcome is an
:class:`~can_protocol.secoc.status.AuthStatus`, and nothing but an OK frame changes
their state (a forged frame cannot move the freshness value on).
"""

from __future__ import annotations

from can_protocol.budget import FD_DLC_SIZES
from can_protocol.secoc.freshness import RxFreshness, TxFreshness
from can_protocol.secoc.mac import MacEngine, authenticator_input
from can_protocol.secoc.status import AuthStatus, Verified

__all__ = ["HeldPdu", "RxStream", "TxStream", "secured_length"]


def secured_length(dlc: int, mac_bits: int, fv_bits: int, fd: bool) -> int:
    """Data bytes of the secured frame: the payload plus the trailer (FD: padded)."""
    n = dlc + (mac_bits + fv_bits + 7) // 8
    return next(s for s in FD_DLC_SIZES if s >= n) if fd else n


class TxStream:
    """The sender of one authenticated message (one data ID)."""

    __slots__ = ("data_id", "fd", "freshness", "fv_bits", "mac_bits")

    def __init__(self, data_id: int, mac_bits: int, fv_bits: int, fd: bool = False) -> None:
        self.data_id, self.mac_bits, self.fv_bits, self.fd = data_id, mac_bits, fv_bits, fd
        self.freshness = TxFreshness()

    def trailer(self, engine: MacEngine, payload: bytes) -> bytes:
        """FV low bits || MAC for the next frame with ``payload`` (and count it)."""
        fv = self.freshness.next()
        mac = engine.mac(authenticator_input(self.data_id, payload, fv), self.mac_bits)
        value = (fv & ((1 << self.fv_bits) - 1)) << self.mac_bits | mac
        return value.to_bytes((self.fv_bits + self.mac_bits + 7) // 8, "big")

    def secure(self, engine: MacEngine, payload: bytes) -> bytes:
        """The secured payload of the next frame (in-frame scheme)."""
        out = bytes(payload) + self.trailer(engine, payload)
        size = secured_length(len(payload), self.mac_bits, self.fv_bits, self.fd)
        return out + bytes(size - len(out))


class RxStream:
    """The receiver of one authenticated message from one sender."""

    __slots__ = ("data_id", "dlc", "fd", "freshness", "fv_bits", "mac_bits", "size")

    def __init__(self, data_id: int, dlc: int, mac_bits: int, fv_bits: int,
                 fd: bool = False, window: int = 16) -> None:
        self.data_id, self.dlc, self.mac_bits, self.fv_bits = data_id, dlc, mac_bits, fv_bits
        self.fd = fd
        self.size = secured_length(dlc, mac_bits, fv_bits, fd)
        self.freshness = RxFreshness(window)

    def verify(self, engine: MacEngine | None, data: bytes) -> Verified:
        """Check an in-frame secured payload; the authentic payload when OK."""
        if engine is None or len(data) != self.size:
            return Verified(AuthStatus.UNAUTHENTICATED)
        nbytes = (self.mac_bits + self.fv_bits + 7) // 8
        payload = bytes(data[:self.dlc])
        if any(data[self.dlc + nbytes:]):
            return Verified(AuthStatus.UNAUTHENTICATED)  # padding must be zeros
        return self.check(engine, payload, bytes(data[self.dlc:self.dlc + nbytes]))

    def check(self, engine: MacEngine | None, payload: bytes, trailer: bytes) -> Verified:
        """Check ``payload`` against its trailer (FV low bits || MAC)."""
        nbytes = (self.mac_bits + self.fv_bits + 7) // 8
        if engine is None or len(trailer) != nbytes or len(payload) != self.dlc:
            return Verified(AuthStatus.UNAUTHENTICATED)
        value = int.from_bytes(trailer, "big")
        mac = value & ((1 << self.mac_bits) - 1)
        low = value >> self.mac_bits
        rx = self.freshness
        fv = rx.candidate(low, self.fv_bits)
        if fv is None:
            return Verified(AuthStatus.STALE if rx.latest is not None
                            else AuthStatus.UNAUTHENTICATED)
        if engine.mac(authenticator_input(self.data_id, payload, fv), self.mac_bits) == mac:
            rx.accept(fv)
            return Verified(AuthStatus.OK, payload, fv)
        older = fv - (1 << self.fv_bits)
        if self.fv_bits and older >= 0 and engine.mac(
                authenticator_input(self.data_id, payload, older), self.mac_bits) == mac:
            return Verified(AuthStatus.STALE, None, older)  # a genuine frame, replayed
        return Verified(AuthStatus.BAD_MAC)


class HeldPdu:
    """The receiver of a ``Separate`` message: holds the latest authentic frame until
    its cryptographic PDU verifies it; nothing is released unverified."""

    __slots__ = ("held", "stream")

    def __init__(self, stream: RxStream) -> None:
        self.stream = stream
        self.held: bytes | None = None

    def hold(self, payload: bytes) -> AuthStatus:
        """Keep the frame (replacing an older unverified one); PENDING."""
        self.held = bytes(payload)
        return AuthStatus.PENDING

    def release(self, engine: MacEngine | None, crypto_pdu: bytes) -> Verified:
        """Check the cryptographic PDU (``link || trailer``) against the held frame;
        the held frame is consumed whatever the outcome."""
        held, self.held = self.held, None
        if held is None or len(crypto_pdu) < 1:
            return Verified(AuthStatus.UNAUTHENTICATED)
        return self.stream.check(engine, held, bytes(crypto_pdu[1:]))
