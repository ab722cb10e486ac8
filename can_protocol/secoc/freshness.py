"""Freshness values: a trip counter and a message counter per stream.

The full freshness value (FV) is 64 bits: a 24-bit trip counter, +1 at every start or
resynchronisation of the sending node and persisted (:mod:`can_protocol.secoc.store`),
above a 40-bit message counter that starts at 0 in every trip and counts the stream's
frames. A frame carries only the low ``bits`` bits of the message counter; the receiver
rebuilds the full value from them and the latest value it accepted
(:func:`reconstruct`) and takes a frame only when the MAC matches and the value is
newer by at most the acceptance window.

>>> latest = full_fv(3, 0x1FF)   # trip 3, message 511 accepted last
>>> hex(reconstruct(latest, 0x02, 8) - full_fv(3, 0))    # low bits wrapped: carry
'0x202'
"""

from __future__ import annotations

__all__ = [
    "COUNTER_BITS",
    "TRIP_BITS",
    "TRIP_MAX",
    "RxFreshness",
    "TxFreshness",
    "counter_of",
    "full_fv",
    "reconstruct",
    "trip_of",
]

TRIP_BITS = 24
COUNTER_BITS = 40
TRIP_MAX = (1 << TRIP_BITS) - 1
_COUNTER_MASK = (1 << COUNTER_BITS) - 1


def full_fv(trip: int, counter: int) -> int:
    """The 64-bit freshness value of message ``counter`` in trip ``trip``."""
    return trip << COUNTER_BITS | counter & _COUNTER_MASK


def trip_of(fv: int) -> int:
    """The trip counter of a full freshness value."""
    return fv >> COUNTER_BITS


def counter_of(fv: int) -> int:
    """The message counter of a full freshness value."""
    return fv & _COUNTER_MASK


def reconstruct(latest: int, low: int, bits: int) -> int:
    """The smallest full FV above ``latest`` whose low ``bits`` bits are ``low``.

    Take ``latest``'s high bits with the received low bits; when that is not above
    ``latest`` the low bits have wrapped since, so carry one into the high bits.
    With no FV bits in the frame the candidate is ``latest + 1``.
    """
    if bits == 0:
        return latest + 1
    step = 1 << bits
    candidate = (latest & ~(step - 1)) | (low & (step - 1))
    return candidate + step if candidate <= latest else candidate


class TxFreshness:
    """The sender's side of one stream: the next message counter of the current trip."""

    __slots__ = ("counter", "trip")

    def __init__(self, trip: int = 0) -> None:
        self.trip = trip
        self.counter = 0

    def start_trip(self, trip: int) -> None:
        """A new trip: message counters from 0."""
        self.trip, self.counter = trip, 0

    def next(self) -> int:
        """The full FV of the next frame (and count it)."""
        fv = full_fv(self.trip, self.counter)
        self.counter += 1
        return fv


class RxFreshness:
    """The receiver's side of one stream: the latest accepted full FV.

    ``latest`` is None until a freshness sync names the sender's trip; after the sync it
    is the value just below the trip's first (``full_fv(trip, 0) - 1``), so the frame
    with message counter 0 is the first one accepted.
    """

    __slots__ = ("latest", "trip", "window")

    def __init__(self, window: int = 16) -> None:
        if window < 1:
            raise ValueError("the acceptance window is at least 1")
        self.latest: int | None = None
        self.trip = 0
        self.window = window

    def start_trip(self, trip: int) -> None:
        """Accept the sender's new trip: its message counters from 0."""
        self.trip = trip
        self.latest = full_fv(trip, 0) - 1

    def candidate(self, low: int, bits: int) -> int | None:
        """The full FV the low bits stand for, or None when it lies beyond the window
        (or the stream has no sync yet)."""
        latest = self.latest
        if latest is None:
            return None
        if bits:
            step = 1 << bits
            fv = (latest & -step) | (low & (step - 1))
            if fv <= latest:
                fv += step
        else:
            fv = latest + 1
        if fv - latest > self.window or fv >> COUNTER_BITS != self.trip:
            return None
        return fv

    def accept(self, fv: int) -> None:
        """Record ``fv`` as the latest accepted value (after its MAC matched)."""
        self.latest = fv
