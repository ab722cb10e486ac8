"""Loop statistics: period jitter and compute time, p50/p99/max over a window."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["LoopStats", "LoopStatsWindow"]


@dataclass(frozen=True)
class LoopStats:
    """Summary of the last window of control periods (all times in microseconds).

    jitter_* : |actual period - nominal period|; compute_* : time from the start of
    a tick to the last frame sent; overruns : total ticks that ended after the next
    deadline; missed : total deadlines skipped; ticks : total ticks; pauses /
    pause_max_us : total ticks that started more than two periods after the one before,
    and the longest such interval; gc_passes : the garbage collector's passes per
    generation, gc_running_passes / gc_running_pause_max_us : those that ran while torque
    was applied, how many of those were of the older generations (0 under the policy, unless
    something else called ``gc.collect``) and the longest of them (all zero without a
    collector policy); cpu_p50_us / cpu_mean_us : the loop thread's CPU time per period
    (``time.thread_time`` from one tick's end to the next: the period's whole work, each
    frame's receive included, not the time the loop slept or waited for the interpreter;
    0 when the loop does not measure it).
    """

    jitter_p50_us: float = 0.0
    jitter_p99_us: float = 0.0
    jitter_max_us: float = 0.0
    compute_p50_us: float = 0.0
    compute_p99_us: float = 0.0
    compute_max_us: float = 0.0
    overruns: int = 0
    missed: int = 0
    ticks: int = 0
    pauses: int = 0
    pause_max_us: float = 0.0
    gc_passes: tuple[int, int, int] = (0, 0, 0)
    gc_running_passes: int = 0
    gc_running_old_passes: int = 0
    gc_running_pause_max_us: float = 0.0
    cpu_p50_us: float = 0.0
    cpu_mean_us: float = 0.0


class LoopStatsWindow:
    """Ring buffer of the last ``size`` periods' jitter, compute time and CPU time [s]."""

    def __init__(self, size: int = 1000) -> None:
        self._jitter = np.zeros(size)
        self._compute = np.zeros(size)
        self._cpu = np.zeros(size)
        self._n = 0
        self.overruns = 0
        self.missed = 0
        self.pauses = 0
        self.pause_max_s = 0.0
        #: a :class:`can_protocol.collector.RealtimeCollector` whose passes are
        #: reported with the loop's figures, or None
        self.collector = None

    def pause(self, interval_s: float) -> bool:
        """Count a pause of ``interval_s`` between two ticks; True if the longest yet."""
        self.pauses += 1
        if interval_s > self.pause_max_s:
            self.pause_max_s = interval_s
            return True
        return False

    def _totals(self) -> dict:
        out = dict(overruns=self.overruns, missed=self.missed, pauses=self.pauses,
                   pause_max_us=self.pause_max_s * 1e6)
        if self.collector is not None:
            gcs = self.collector.stats()
            out.update(gc_passes=gcs.passes, gc_running_passes=sum(gcs.running_passes),
                       gc_running_old_passes=gcs.running_passes[1] + gcs.running_passes[2],
                       gc_running_pause_max_us=gcs.running_pause_max_us)
        return out

    def add(self, jitter_s: float, compute_s: float, cpu_s: float = 0.0) -> None:
        """Record one period: |period error|, compute time and the loop's CPU time [s]."""
        i = self._n % self._jitter.size
        self._jitter[i] = abs(jitter_s)
        self._compute[i] = compute_s
        self._cpu[i] = cpu_s
        self._n += 1

    @property
    def ticks(self) -> int:
        return self._n

    def summary(self) -> LoopStats:
        """Percentiles over the window (zeros before the first period)."""
        n = min(self._n, self._jitter.size)
        if n == 0:
            return LoopStats(**self._totals())
        j = self._jitter[:n] * 1e6
        c = self._compute[:n] * 1e6
        cpu = self._cpu[:n] * 1e6
        jp = np.percentile(j, [50, 99])
        cp = np.percentile(c, [50, 99])
        return LoopStats(
            jitter_p50_us=float(jp[0]), jitter_p99_us=float(jp[1]), jitter_max_us=float(j.max()),
            compute_p50_us=float(cp[0]), compute_p99_us=float(cp[1]),
            compute_max_us=float(c.max()),
            cpu_p50_us=float(np.median(cpu)), cpu_mean_us=float(cpu.mean()),
            ticks=self._n, **self._totals(),
        )
