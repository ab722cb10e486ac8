"""Real-time shell of the controller: a fixed-rate loop on the wall clock.

Deadlines are absolute, ``t0 + k T``, so the loop never drifts by sleeping a period
after its work. Between deadlines the loop blocks in ``bus.recv`` (that is its sleep)
and hands every frame to the core with its receive time; behind a deadline it still
reads up to ``can_protocol.rxwait.LATE_READS`` frames already queued before it ticks
(:func:`can_protocol.rxwait.receive_until`, the emulator's wait too). At a deadline it ticks the
core and sends what the tick returns. A tick that ends after the next deadline is an
overrun; deadlines already missed are skipped (counted), never bunched up.
Period jitter (|actual period - T|) and compute time go into
:class:`firmware_py.runtime.stats.LoopStatsWindow`; their p50/p99/max reach the status
frame through ``core.report_loop`` and the log every ``log_period_s``. A tick that starts
more than two periods after the one before is a pause the loop could not avoid (a page
fault, a neighbour, a stall of the interpreter): it is logged at once with its length
and counted (``LoopStats.pauses``, ``pause_max_us``).

With a :class:`can_protocol.collector.RealtimeCollector` the garbage collector's
passes run in the period's slack, after the frames are sent, and only young ones while
torque is applied; their count and longest pause reach the statistics too, as does
the loop's own CPU time per period (``time.thread_time``: what the control cycle costs
this computer, the receive included, whatever else runs beside it).
"""

from __future__ import annotations

import errno
import logging
import math
import threading
import time
from collections.abc import Callable
from typing import Any

import can

from can_protocol.collector import RealtimeCollector
from can_protocol.rxwait import receive_until
from firmware_py.runtime.stats import LoopStats, LoopStatsWindow
from firmware_py.runtime.supervisor import TORQUE_STATES

__all__ = ["run_realtime", "send_frames", "bus_error_kind"]

log = logging.getLogger(__name__)


def bus_error_kind(exc: BaseException) -> str:
    """``"enobufs"`` for a full transmit queue (python-can: "Transmit buffer full"), else
    ``"bus_error"``."""
    code = getattr(exc, "error_code", None) or getattr(exc, "errno", None)
    if code == errno.ENOBUFS or "buffer full" in str(exc).lower():
        return "enobufs"
    return "bus_error"


def send_frames(core: Any, bus: can.BusABC, frames: list[can.Message], now: float,
                listener: can.Listener | None = None) -> int:
    """Send ``frames``; a failed send is reported to the core (which faults) and counted.

    Returns the number of failed sends. ``listener`` (a recorder) sees every frame sent.
    """
    failed = 0
    for frame in frames:
        try:
            bus.send(frame)
        except (can.CanError, OSError) as exc:
            failed += 1
            core.report_bus_error(bus_error_kind(exc), now)
            continue
        if listener is not None:
            frame.is_rx = False
            listener.on_message_received(frame)
    return failed


def run_realtime(core: Any, bus: can.BusABC, period_s: float, *,
                 duration_s: float | None = None,
                 stop: threading.Event | None = None,
                 clock: Callable[[], float] = time.monotonic,
                 listener: can.Listener | None = None,
                 log_period_s: float = 5.0,
                 window: int = 2000,
                 collector: RealtimeCollector | None = None) -> LoopStats:
    """Run ``core`` at ``1 / period_s`` on ``bus`` until ``duration_s`` or ``stop``.

    Returns the statistics of the last window (also logged every ``log_period_s``).
    Times passed to the core are seconds of ``clock`` since the loop started.
    ``collector`` (already frozen by the caller) runs its due pass in each period's slack.
    """
    stats = LoopStatsWindow(window)
    stats.collector = collector
    pause_s = 2.0 * period_s
    last_pause_log = -math.inf
    origin = clock()

    def since() -> float:
        return clock() - origin

    k = 0
    deadline = 0.0
    prev_start: float | None = None
    next_log = log_period_s
    report_every = max(1, int(round(0.1 / period_s)))
    summary = LoopStats()
    cpu_prev = time.thread_time()
    while True:
        if stop is not None and stop.is_set():
            break
        if duration_s is not None and deadline > duration_s:
            break
        # wait for the deadline, receiving as we go; behind it, still read the frames
        # already queued (bounded): a controller that never keeps up must still take an
        # arm command and every sensor frame (can_protocol.rxwait)
        try:
            receive_until(bus, deadline, since, core.handle, listener=listener)
        except (can.CanError, OSError) as exc:
            # interface down, controller error: fault (zero torque) and keep the loop
            # alive, so that the torque frames resume once the bus is back
            core.report_bus_error(bus_error_kind(exc), since())
            time.sleep(max(0.0, deadline - since()))
        start = clock() - origin
        paused = prev_start is not None and start - prev_start > pause_s
        if paused:
            # before the tick judges the sensors' freshness: the silence was ours
            core.report_pause(start - prev_start - period_s, start)
        frames = core.tick(start)
        send_frames(core, bus, frames, start, listener)
        end = clock() - origin
        jitter = 0.0 if prev_start is None else (start - prev_start) - period_s
        if paused:
            longest = stats.pause(start - prev_start)
            # every new longest one, else at most one line a second (a slow guest pauses
            # all the time)
            if longest or start - last_pause_log >= 1.0:
                last_pause_log = start
                log.warning("loop: paused %.1f ms before t = %.3f s (period %.1f ms, "
                            "%d pauses so far, state %s)", 1e3 * (start - prev_start), start,
                            1e3 * period_s, stats.pauses, core.state)
        prev_start = start
        cpu = time.thread_time()
        stats.add(jitter, end - start, cpu - cpu_prev)
        cpu_prev = cpu
        k += 1
        deadline = k * period_s
        overran = end > deadline
        if overran:
            stats.overruns += 1
            skip = math.ceil((end - deadline) / period_s)
            stats.missed += skip
            k += skip
            deadline = k * period_s
        core.report_overrun(overran)
        if collector is not None:
            collector.after_tick(core.state in TORQUE_STATES)
        if stats.ticks % report_every == 0:
            summary = stats.summary()
            core.report_loop(summary)
        if end >= next_log:
            next_log += log_period_s
            log.info("loop: jitter p50/p99/max %.0f/%.0f/%.0f us, compute p50/p99/max "
                     "%.0f/%.0f/%.0f us, cpu per period p50/mean %.0f/%.0f us, overruns %d, "
                     "pauses %d (max %.1f ms), collector passes while running %d (max %.0f "
                     "us), state %s", summary.jitter_p50_us, summary.jitter_p99_us,
                     summary.jitter_max_us, summary.compute_p50_us, summary.compute_p99_us,
                     summary.compute_max_us, summary.cpu_p50_us, summary.cpu_mean_us,
                     summary.overruns, summary.pauses, summary.pause_max_us / 1e3,
                     summary.gc_running_passes, summary.gc_running_pause_max_us, core.state)
    summary = stats.summary()
    core.report_loop(summary)
    return summary
