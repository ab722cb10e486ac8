"""Per-stream statistics of received frames: rate, age, E2E rejections.

Rates are counted over a sliding window of bus timestamps (``window_s``): the rate is
``n / window_s`` for the ``n`` frames stamped within the window before ``now`` (so a
stream that stops decays to 0 over one window), or ``(n - 1) / (t_last - t_first)``
while the stream is younger than the window; the age is ``now - t_last``. Pure: times
come in as arguments.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

__all__ = ["StreamStats", "StreamRow"]


@dataclass(frozen=True)
class StreamRow:
    """One stream as the screen shows it (rate [Hz], age [s], counts)."""

    name: str
    frames: int
    rate_hz: float
    age_s: float
    rejected: int
    last_reject: str


@dataclass
class StreamStats:
    """Counts and a window of timestamps of one stream."""

    name: str
    maxlen: int = 2048
    frames: int = 0
    rejected: int = 0
    last_reject: str = ""
    stamps: deque = field(default_factory=deque)
    first: float = math.nan

    def __post_init__(self) -> None:
        self.stamps = deque(maxlen=self.maxlen)

    def accept(self, t: float) -> None:
        """A valid frame stamped ``t`` [s]."""
        if not self.frames:
            self.first = t
        self.frames += 1
        self.stamps.append(t)

    def reject(self, t: float, reason: str) -> None:
        """A frame of this stream that failed an E2E check (it still arrived)."""
        self.rejected += 1
        self.last_reject = reason

    def rate(self, now: float, window_s: float) -> float:
        """Frames per second over the window ending at ``now`` (0 with fewer than two)."""
        stamps = self.stamps
        if not stamps or now - stamps[-1] > window_s:
            return 0.0
        lo = now - window_s
        n, first = 0, stamps[-1]
        for t in reversed(stamps):
            if t < lo:
                break
            n, first = n + 1, t
        if now - self.first >= window_s:
            return n / window_s
        span = stamps[-1] - first
        return (n - 1) / span if n > 1 and span > 0 else 0.0

    def age(self, now: float) -> float:
        """Seconds since the last valid frame (inf before the first)."""
        return now - self.stamps[-1] if self.stamps else float("inf")

    def row(self, now: float, window_s: float) -> StreamRow:
        return StreamRow(self.name, self.frames, self.rate(now, window_s), self.age(now),
                         self.rejected, self.last_reject)
