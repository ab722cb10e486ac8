"""The classic-CAN stream authenticator: one MAC per node every N control periods.

On classic CAN at 1 Mbit/s the 500 Hz sensor and torque frames have no room for a MAC.
Each node that sends ``Window`` messages sends instead, every ``SecOCWindowPeriods``
periods, an ``AuthWindow`` frame: the low 8 bits of its window counter and the leading
24 bits of

    CMAC(K, data ID of the authenticator || for each covered stream, by data ID:
            data ID || frame count || the frames' lengths || their payloads, in
            arrival order || full FV of the window)

over every frame of the node's covered messages since its previous authenticator. A
node's frames reach the bus in the order it queues them (a FIFO transmit queue), and
the authenticator ranks below every frame of the contract, so every receiver sees the
same frames in each window. Receivers use the covered frames at once (they are
PENDING) and learn at the authenticator whether all of them were genuine: a forged,
replayed, lost or extra frame makes the window BAD_MAC; a window that grows past its
bound without an authenticator is UNAUTHENTICATED. docs/protocol.md gives the time from
a forged frame to the safe state.
"""

from __future__ import annotations

from typing import NamedTuple

from can_protocol.secoc.freshness import RxFreshness, TxFreshness
from can_protocol.secoc.mac import MacEngine
from can_protocol.secoc.status import AuthStatus

__all__ = ["WindowReceiver", "WindowResult", "WindowSender"]

MAC_BITS = 24
FV_BITS = 8


class WindowResult(NamedTuple):
    """The outcome of one window: its status and how many frames it covered."""

    status: AuthStatus
    frames: int
    fv: int | None = None


class _Stream:
    """One covered stream's frames in the open window: their payloads in arrival order
    (what the MAC takes is built from them at the authenticator: one append per frame)."""

    __slots__ = ("chunks",)

    def __init__(self) -> None:
        self.chunks: list[bytes | bytearray] = []

    def add(self, payload: bytes | bytearray) -> None:
        self.chunks.append(payload)


class _Window:
    """The frames of the open window, per covered stream (data ID -> :class:`_Stream`)."""

    __slots__ = ("_head", "_lists", "auth_id", "data", "frames", "streams")

    def __init__(self, auth_id: int, streams: tuple[int, ...]) -> None:
        self.auth_id = auth_id
        self.streams = tuple(sorted(streams))
        self.data: dict[int, _Stream] = {s: _Stream() for s in self.streams}
        self.frames = 0
        # the message's constant parts, built once: its data ID, each stream's data ID
        self._head = auth_id.to_bytes(2, "big")
        self._lists = tuple((s.to_bytes(2, "big"), self.data[s]) for s in self.streams)

    def message(self, fv: int) -> bytes:
        parts = [self._head]
        extend = parts.extend
        for sid, stream in self._lists:
            chunks = stream.chunks
            n = len(chunks)
            extend((sid, _COUNTS[n] if n < 256 else n.to_bytes(2, "big"),
                    bytes(map(len, chunks)), *chunks))
        parts.append(fv.to_bytes(8, "big"))
        return b"".join(parts)

    def clear(self) -> None:
        for _, stream in self._lists:
            stream.chunks.clear()
        self.frames = 0


_COUNTS = tuple(n.to_bytes(2, "big") for n in range(256))


def _pack(fv: int, mac: int) -> bytes:
    return ((fv & 0xFF) << MAC_BITS | mac).to_bytes(4, "big")


class WindowSender:
    """A node's side: collects the frames it sends, builds the authenticator."""

    __slots__ = ("_window", "freshness")

    def __init__(self, auth_id: int, streams: tuple[int, ...]) -> None:
        self._window = _Window(auth_id, streams)
        self.freshness = TxFreshness()

    def cover(self, data_id: int, payload: bytes) -> None:
        """Add a frame the node sends (ignored when its message is not covered)."""
        window = self._window
        stream = window.data.get(data_id)
        if stream is not None:
            stream.add(payload)
            window.frames += 1

    @property
    def frames(self) -> int:
        """Frames in the open window."""
        return self._window.frames

    def start_trip(self, trip: int) -> None:
        """A new trip: window counter 0 (send :meth:`authenticator` first to close the
        open window, or its frames stay unverified)."""
        self.freshness.start_trip(trip)
        self._window.clear()

    def authenticator(self, engine: MacEngine) -> bytes:
        """The ``AuthWindow`` payload closing the open window; a new window opens."""
        fv = self.freshness.next()
        mac = engine.mac(self._window.message(fv), MAC_BITS)
        self._window.clear()
        return _pack(fv, mac)


class WindowReceiver:
    """A receiver's side for one sending node."""

    __slots__ = ("_window", "freshness", "max_frames")

    def __init__(self, auth_id: int, streams: tuple[int, ...], max_frames: int,
                 window: int = 4) -> None:
        self._window = _Window(auth_id, streams)
        self.freshness = RxFreshness(window)
        self.max_frames = max_frames

    @property
    def frames(self) -> int:
        """Frames received in the open window (used, not verified yet)."""
        return self._window.frames

    def observe(self, data_id: int, payload: bytes) -> AuthStatus:
        """A covered frame arrived: PENDING until the authenticator; UNAUTHENTICATED
        without a sync, for a message the node does not send, or past the bound."""
        window = self._window
        stream = window.data.get(data_id)
        if (stream is None or window.frames >= self.max_frames
                or self.freshness.latest is None):
            return AuthStatus.UNAUTHENTICATED
        stream.add(payload)
        window.frames += 1
        return AuthStatus.PENDING

    def start_trip(self, trip: int) -> int:
        """The sender's new trip; returns how many frames of the open window are
        dropped unverified."""
        dropped = self._window.frames
        self.freshness.start_trip(trip)
        self._window.clear()
        return dropped

    def check(self, engine: MacEngine | None, data: bytes) -> WindowResult:
        """Verify the window against an ``AuthWindow`` payload; a new window opens
        whatever the outcome (a failed window's frames are never verified)."""
        frames = self._window.frames
        rx = self.freshness
        if engine is None or len(data) != 4 or rx.latest is None:
            self._window.clear()
            return WindowResult(AuthStatus.UNAUTHENTICATED, frames)
        value = int.from_bytes(data, "big")
        fv = rx.candidate(value >> MAC_BITS, FV_BITS)
        if fv is None:
            self._window.clear()
            return WindowResult(AuthStatus.STALE, frames)
        ok = engine.mac(self._window.message(fv), MAC_BITS) == value & 0xFFFFFF
        self._window.clear()
        if not ok:
            return WindowResult(AuthStatus.BAD_MAC, frames)
        rx.accept(fv)
        return WindowResult(AuthStatus.OK, frames, fv)
