"""Put a recorded trace back on a bus with its recorded timing, like ``canplayer``.

Frame ``i`` of loop ``j`` is due at ``start + (j L + t_i - t_0) / speed`` on the
player's clock, with ``L`` the trace span plus one median frame interval (so the
first frame of a loop does not land on the last one of the previous loop).
Deadlines are absolute, so sleeping late once does not shift every later frame.
Frames without timestamps (candump's default format without ``-t``), or all frames
with ``ignore_timestamps``, are sent ``gap_s`` apart (canplayer's ``-g``).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Collection, Iterator
from dataclasses import dataclass

import can
import numpy as np

from hil_bench.trace.frames import FLAG_ERROR, Trace

__all__ = ["PlayStats", "schedule", "play_to_bus"]


@dataclass
class PlayStats:
    """What :func:`play_to_bus` did (times in seconds)."""

    sent: int = 0
    failed: int = 0
    loops: int = 0
    late_max_s: float = 0.0
    wall_s: float = 0.0


def schedule(trace: Trace, rows: np.ndarray, *, speed: float = 1.0, loops: int = 1,
             gap_s: float = 0.001, ignore_timestamps: bool = False,
             ) -> Iterator[tuple[float, int, int]]:
    """Yield ``(due offset [s], row, loop)`` for every frame to send, in order.

    ``loops=0`` repeats forever.
    """
    if speed <= 0:
        raise ValueError(f"speed must be positive, got {speed}")
    if rows.size == 0:
        return
    t = trace.t[rows]
    if ignore_timestamps or not np.isfinite(t).all():
        offsets = np.arange(rows.size) * gap_s
        step = gap_s
    else:
        offsets = t - t[0]
        step = float(np.median(np.diff(t))) if rows.size > 1 else gap_s
        step = step if step > 0 else gap_s
    period = float(offsets[-1]) + step
    j = 0
    while loops == 0 or j < loops:
        base = j * period
        for off, row in zip(offsets.tolist(), rows.tolist(), strict=True):
            yield (base + off) / speed, row, j
        j += 1


def play_to_bus(trace: Trace, bus: can.BusABC, *, speed: float = 1.0, loops: int = 1,
                gap_s: float = 0.001, ignore_timestamps: bool = False,
                include_ids: Collection[int] | None = None,
                exclude_ids: Collection[int] = (),
                clock: Callable[[], float] = time.perf_counter,
                sleep: Callable[[float], None] = time.sleep,
                should_stop: Callable[[], bool] = lambda: False) -> PlayStats:
    """Send the frames of ``trace`` on ``bus`` with their recorded spacing.

    Parameters
    ----------
    speed : float
        Time scale: 2.0 plays twice as fast.
    loops : int
        Number of passes, 0 = until ``should_stop()`` (or Ctrl-C).
    include_ids, exclude_ids : collections of int
        Arbitration IDs to send / to leave out (e.g. the frames of the node that
        the replay is meant to drive).  Error frames are never sent.
    clock, sleep : callables
        Injected for tests (a simulated clock); default the wall clock.
    """
    keep = (trace.flags & FLAG_ERROR) == 0
    if include_ids is not None:
        keep &= np.isin(trace.arbitration_id, np.fromiter(include_ids, dtype=np.uint32))
    if exclude_ids:
        keep &= ~np.isin(trace.arbitration_id, np.fromiter(exclude_ids, dtype=np.uint32))
    rows = np.flatnonzero(keep)
    make_message, _ = trace.message_factory()
    stats = PlayStats()
    start = clock()
    for due, row, loop in schedule(trace, rows, speed=speed, loops=loops, gap_s=gap_s,
                                   ignore_timestamps=ignore_timestamps):
        if should_stop():
            break
        now = clock()
        wait = start + due - now
        if wait > 0:
            sleep(wait)
        else:
            stats.late_max_s = max(stats.late_max_s, -wait)
        msg = make_message(row)
        msg.channel = None  # the bus's own channel, not the recorded one
        msg.is_rx = False
        try:
            bus.send(msg)
            stats.sent += 1
        except can.CanError:
            stats.failed += 1
        stats.loops = loop + 1
    stats.wall_s = clock() - start
    return stats
