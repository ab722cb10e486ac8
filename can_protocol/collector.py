"""The cyclic garbage collector of a real-time process, kept out of the running period.

CPython frees acyclic garbage by reference counting at once; its cyclic collector runs a
pass of generation n whenever allocation counts cross its thresholds, wherever the
interpreter happens to be, and a pass walks every tracked object of its generations. In
a process holding numba's, scipy's and a recording's objects a full pass took up to
142 ms (docs/runtime.md, "The collector"): longer than the drives' 50 ms watchdog.

:class:`RealtimeCollector` is the policy of every real-time loop of the project (the
controller, the emulator standing for the robot, the in-process demo):

1. :meth:`freeze` after start-up and warm-up: one full pass, then ``gc.freeze()`` moves
   every object alive to the permanent generation that no later pass walks, and
   automatic collection is switched off;
2. :meth:`after_tick`, called in the period's slack (after the frames are sent): while
   torque is applied only generation 0 is collected, and only once its count crossed
   ``young_limit``; in a state without torque the older generations follow CPython's own
   schedule (``threshold1`` / ``threshold2`` passes of the younger one), so a full pass
   never runs while the robot is driven;
3. every pass, ours or any other (a library calling ``gc.collect``), is timed through
   ``gc.callbacks`` and counted by generation, apart for the passes that ran while
   torque was applied: :meth:`stats`;
4. :meth:`release` switches automatic collection back on as it was (a loop that ends
   leaves the process as it found it; the frozen objects stay frozen).

A process that is no control loop but must answer promptly (the operator's console, whose
E-stop key goes to the bus) keeps CPython's automatic passes, which its user interface
needs, and only freezes its start-up heap (:func:`freeze_heap`), so that no pass walks
the interpreter's, the libraries' and the interface's objects again.

The hot path makes no reference cycles (measured: the garbage a pass finds after a
lock-step run does not grow with its length, ``benchmarks/bench_collector.py``), so with
automatic passes off nothing accumulates; the young passes are a bound, not a need.
"""

from __future__ import annotations

import gc
import time
from collections.abc import Callable
from dataclasses import dataclass

__all__ = ["CollectorStats", "RealtimeCollector", "collector_for", "freeze_heap"]


@dataclass(frozen=True)
class CollectorStats:
    """Passes of the collector since :meth:`RealtimeCollector.freeze`.

    passes : per generation (0, 1, 2); pause_max_us : the longest pass per generation;
    running_passes / running_pause_max_us : the passes per generation (and the longest of
    any) while torque was applied: only young ones, unless something outside the policy
    called ``gc.collect``; frozen : objects moved to the permanent generation at the
    freeze.
    """

    passes: tuple[int, int, int] = (0, 0, 0)
    pause_max_us: tuple[float, float, float] = (0.0, 0.0, 0.0)
    running_passes: tuple[int, int, int] = (0, 0, 0)
    running_pause_max_us: float = 0.0
    frozen: int = 0


class RealtimeCollector:
    """Collector policy of one real-time process (see the module docstring).

    young_limit : generation 0 count (tracked allocations minus deallocations) above which
    a young pass runs in the slack; ``gc.get_threshold()`` gives the older generations'
    schedule in states without torque. ``clock`` times the passes.
    """

    def __init__(self, *, young_limit: int = 2000,
                 clock: Callable[[], float] = time.perf_counter) -> None:
        if young_limit < 1:
            raise ValueError(f"young_limit must be >= 1, got {young_limit}")
        self.young_limit = young_limit
        self._clock = clock
        self._passes = [0, 0, 0]
        self._pause_max = [0.0, 0.0, 0.0]
        self._running_passes = [0, 0, 0]
        self._running_pause_max = 0.0
        self._frozen = 0
        self._torque = False
        self._t_start: float | None = None
        self._was_enabled: bool | None = None
        self._installed = False

    # -- the two calls of a loop --------------------------------------------------------
    def freeze(self) -> int:
        """Collect everything once, freeze what is alive, switch automatic passes off.

        Returns the number of objects frozen. Call after the start-up and the kernels'
        warm-up, before the first period.
        """
        if self._was_enabled is None:
            self._was_enabled = gc.isenabled()
        gc.disable()
        self._frozen = freeze_heap()
        self._install()
        return self._frozen

    def after_tick(self, torque_on: bool) -> int:
        """In the period's slack: run the pass that is due, if any; return its generation
        (-1 for none). ``torque_on``: the state applies torque (only young passes then)."""
        self._torque = torque_on
        count0, count1, count2 = gc.get_count()
        if count0 < self.young_limit:
            return -1
        if torque_on:
            gc.collect(0)
            return 0
        _, threshold1, threshold2 = gc.get_threshold()
        generation = 0
        if count1 >= threshold1:
            generation = 2 if count2 >= threshold2 else 1
        gc.collect(generation)
        return generation

    def release(self) -> None:
        """Automatic collection back as it was before :meth:`freeze`; timing hook removed."""
        if self._installed:
            gc.callbacks.remove(self._on_pass)
            self._installed = False
        if self._was_enabled:
            gc.enable()
        self._was_enabled = None

    # -- what happened --------------------------------------------------------------------
    def stats(self) -> CollectorStats:
        """Passes and their longest pauses since :meth:`freeze`."""
        return CollectorStats(
            passes=(self._passes[0], self._passes[1], self._passes[2]),
            pause_max_us=(self._pause_max[0] * 1e6, self._pause_max[1] * 1e6,
                          self._pause_max[2] * 1e6),
            running_passes=(self._running_passes[0], self._running_passes[1],
                            self._running_passes[2]),
            running_pause_max_us=self._running_pause_max * 1e6,
            frozen=self._frozen)

    def _install(self) -> None:
        if not self._installed:
            gc.callbacks.append(self._on_pass)
            self._installed = True

    def _on_pass(self, phase: str, info: dict) -> None:
        if phase == "start":
            self._t_start = self._clock()
            return
        if self._t_start is None:
            return
        pause = self._clock() - self._t_start
        self._t_start = None
        g = min(int(info.get("generation", 2)), 2)
        self._passes[g] += 1
        if pause > self._pause_max[g]:
            self._pause_max[g] = pause
        if self._torque:
            self._running_passes[g] += 1
            if pause > self._running_pause_max:
                self._running_pause_max = pause

    def __enter__(self) -> RealtimeCollector:
        self.freeze()
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def freeze_heap() -> int:
    """One full pass, then every object alive frozen (``gc.freeze()``); automatic passes
    stay as they are. Returns the number of objects frozen."""
    gc.collect()
    gc.freeze()
    return gc.get_freeze_count()


def collector_for(policy: str, young_limit: int = 2000) -> RealtimeCollector | None:
    """The collector of ``[runtime] collector``: a :class:`RealtimeCollector` for
    ``"frozen"``, None (CPython's automatic collector left as it is) for ``"python"``."""
    if policy == "python":
        return None
    if policy != "frozen":
        raise ValueError(f"collector must be 'frozen' or 'python', got {policy!r}")
    return RealtimeCollector(young_limit=young_limit)
