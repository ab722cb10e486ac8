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
from can_protocol.secoc.freshness import COUNTER_BITS, RxFreshness, TxFreshness
from can_protocol.secoc.mac import MacEngine
from can_protocol.secoc.status import AuthStatus, Verified

__all__ = ["HeldPdu", "RxStream", "TxStream", "secured_length"]


def secured_length(dlc: int, mac_bits: int, fv_bits: int, fd: bool) -> int:
    """Data bytes of the secured frame: the payload plus the trailer (FD: padded)."""
    n = dlc + (mac_bits + fv_bits + 7) // 8
    return next(s for s in FD_DLC_SIZES if s >= n) if fd else n


_new = tuple.__new__  # a NamedTuple without its constructor's argument handling
_OK = AuthStatus.OK
_UNAUTHENTICATED = Verified(AuthStatus.UNAUTHENTICATED)
_STALE = Verified(AuthStatus.STALE)
_BAD_MAC = Verified(AuthStatus.BAD_MAC)


class TxStream:
    """The sender of one authenticated message (one data ID)."""

    __slots__ = ("_prefix", "data_id", "fd", "freshness", "fv_bits", "mac_bits")

    def __init__(self, data_id: int, mac_bits: int, fv_bits: int, fd: bool = False) -> None:
        if mac_bits % 8 or fv_bits % 8:
            raise ValueError("in-frame MAC and FV are whole bytes")
        self.data_id, self.mac_bits, self.fv_bits, self.fd = data_id, mac_bits, fv_bits, fd
        self._prefix = data_id.to_bytes(2, "big")
        self.freshness = TxFreshness()

    def trailer(self, engine: MacEngine, payload: bytes) -> bytes:
        """FV low bits || MAC for the next frame with ``payload`` (and count it)."""
        fv = self.freshness.next()
        tag = engine.tag(self._prefix + payload + fv.to_bytes(8, "big"))
        low = (fv & ((1 << self.fv_bits) - 1)).to_bytes(self.fv_bits // 8, "big")
        return low + tag[:self.mac_bits // 8]

    def secure(self, engine: MacEngine, payload: bytes) -> bytes:
        """The secured payload of the next frame (in-frame scheme)."""
        out = bytes(payload) + self.trailer(engine, payload)
        size = secured_length(len(payload), self.mac_bits, self.fv_bits, self.fd)
        return out + bytes(size - len(out))


class RxStream:
    """The receiver of one authenticated message from one sender (whole-byte FV and
    MAC, as the contract's in-frame and separate schemes have)."""

    __slots__ = ("_end", "_fv_bytes", "_mac_bytes", "_prefix", "data_id", "dlc", "fd",
                 "freshness", "fv_bits", "mac_bits", "size")

    def __init__(self, data_id: int, dlc: int, mac_bits: int, fv_bits: int,
                 fd: bool = False, window: int = 16) -> None:
        if mac_bits % 8 or fv_bits % 8:
            raise ValueError("in-frame MAC and FV are whole bytes")
        self.data_id, self.dlc, self.mac_bits, self.fv_bits = data_id, dlc, mac_bits, fv_bits
        self.fd = fd
        self.size = secured_length(dlc, mac_bits, fv_bits, fd)
        self._fv_bytes, self._mac_bytes = fv_bits // 8, mac_bits // 8
        self._end = dlc + self._fv_bytes + self._mac_bytes
        self._prefix = data_id.to_bytes(2, "big")
        self.freshness = RxFreshness(window)

    def verify(self, engine: MacEngine | None, data: bytes) -> Verified:
        """Check an in-frame secured payload; the authentic payload when OK."""
        if engine is None or len(data) != self.size:
            return _UNAUTHENTICATED
        dlc, end = self.dlc, self._end
        if end != self.size and any(data[end:]):
            return _UNAUTHENTICATED  # padding must be zeros
        cut = dlc + self._fv_bytes
        low = data[dlc] if cut - dlc == 1 else int.from_bytes(data[dlc:cut], "big")
        return self._check(engine, data[:dlc], low, data[cut:end])

    def check(self, engine: MacEngine | None, payload: bytes, trailer: bytes) -> Verified:
        """Check ``payload`` against its trailer (FV low bits || MAC)."""
        if (engine is None or len(trailer) != self._fv_bytes + self._mac_bytes
                or len(payload) != self.dlc):
            return _UNAUTHENTICATED
        cut = self._fv_bytes
        return self._check(engine, payload, int.from_bytes(trailer[:cut], "big"),
                           trailer[cut:])

    def _check(self, engine: MacEngine, payload: bytes, low: int, mac: bytes) -> Verified:
        rx = self.freshness
        latest = rx.latest
        if latest is None:
            return _UNAUTHENTICATED
        bits = self.fv_bits
        if bits:  # reconstruct (freshness.reconstruct), inline on the hot path
            step = 1 << bits
            fv = (latest & -step) | low
            if fv <= latest:
                fv += step
        else:
            fv = latest + 1
        if fv - latest > rx.window or fv >> COUNTER_BITS != rx.trip:
            return _STALE
        prefix = self._prefix
        if engine.tag(prefix + payload + fv.to_bytes(8, "big"))[:self._mac_bytes] == mac:
            rx.latest = fv
            return _new(Verified, (_OK, bytes(payload), fv))
        older = fv - (1 << bits)
        if bits and older >= 0 and engine.tag(
                prefix + payload + older.to_bytes(8, "big"))[:self._mac_bytes] == mac:
            return _new(Verified, (AuthStatus.STALE, None, older))  # a genuine frame, replayed
        return _BAD_MAC


class HeldPdu:
    """The receiver of a ``Separate`` message: holds the latest authentic frame until
    its cryptographic PDU verifies it; nothing is released unverified."""

    __slots__ = ("held", "link", "stream")

    def __init__(self, stream: RxStream, link: int) -> None:
        self.stream, self.link = stream, link
        self.held: bytes | None = None

    def hold(self, payload: bytes) -> AuthStatus:
        """Keep the frame (replacing an older unverified one); PENDING."""
        self.held = bytes(payload)
        return AuthStatus.PENDING

    def release(self, engine: MacEngine | None, crypto_pdu: bytes) -> Verified:
        """Check the cryptographic PDU (``link || trailer``: the link is the held
        message's function code) against the held frame; the held frame is consumed
        whatever the outcome."""
        held, self.held = self.held, None
        if held is None or len(crypto_pdu) < 1 or crypto_pdu[0] != self.link:
            return _UNAUTHENTICATED
        return self.stream.check(engine, held, bytes(crypto_pdu[1:]))
