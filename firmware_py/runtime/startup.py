"""What a start-up cost: the numba kernels loaded from the cache or compiled, and how long.

numba counts, per dispatcher, the signatures it loaded from its on-disk cache
(``stats.cache_hits``) and those it compiled because the cache had none
(``stats.cache_misses``); a kernel without ``cache=True`` compiles in memory every time.
:func:`kernel_census` reads those counters off every kernel of the project's modules;
:func:`build_timed` builds a :class:`ControllerCore` and reports the census of that build.
"""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from numba.core.dispatcher import Dispatcher

from firmware_py.config.controller import ControllerConfig
from firmware_py.runtime.auth import controller_node
from firmware_py.runtime.core import ControllerCore

__all__ = ["KernelCensus", "StartupReport", "build_timed", "kernel_census", "process_age_s"]

_PACKAGES = ("firmware_py.", "hil_bench.")


@dataclass
class KernelCensus:
    """Signatures ``loaded`` from the cache, ``compiled`` (cache enabled, entry missing)
    and ``uncached`` (compiled in memory: a kernel without ``cache=True``), each a list
    of ``module.function(signature)``."""

    loaded: list[str] = field(default_factory=list)
    compiled: list[str] = field(default_factory=list)
    uncached: list[str] = field(default_factory=list)

    def minus(self, before: KernelCensus) -> KernelCensus:
        """What changed since ``before`` (counters only grow)."""
        return KernelCensus(_sub(self.loaded, before.loaded),
                            _sub(self.compiled, before.compiled),
                            _sub(self.uncached, before.uncached))


def _sub(now: list[str], before: list[str]) -> list[str]:
    left = list(before)
    out = []
    for item in now:
        if item in left:
            left.remove(item)
        else:
            out.append(item)
    return out


def _dispatchers() -> dict[int, tuple[str, Dispatcher]]:
    found: dict[int, tuple[str, Dispatcher]] = {}
    # copies, not list(d.items()): another thread may import meanwhile (the emulator
    # beside an in-process controller), and dict.copy() takes the dict in one step where
    # iterating it can let that thread in (a collector pass) and fail with "dictionary
    # changed size during iteration"
    for name, module in sys.modules.copy().items():
        if module is None or not name.startswith(_PACKAGES):
            continue
        for attr, value in vars(module).copy().items():
            if isinstance(value, Dispatcher) and value.py_func.__module__ == name:
                found[id(value)] = (f"{name}.{attr}", value)
    return found


def kernel_census() -> KernelCensus:
    """Every signature compiled or loaded so far by the project's kernels."""
    census = KernelCensus()
    for name, disp in _dispatchers().values():
        stats = disp.stats
        cached = stats.cache_path is not None and disp._cache.__class__.__name__ != "NullCache"
        for sig in disp.signatures:
            label = f"{name}({', '.join(str(t) for t in sig)})"
            if not cached:
                census.uncached.append(label)
            elif stats.cache_hits.get(sig, 0):
                census.loaded.append(label)
            else:
                census.compiled.append(label)
    return census


@dataclass(frozen=True)
class StartupReport:
    """One build of the core: ``seconds`` to build it, ``kernels`` (what that build loaded
    or compiled) and the process's age when it was done (None off Linux)."""

    seconds: float
    kernels: KernelCensus
    process_age_s: float | None

    @property
    def warm(self) -> bool:
        """True when nothing had to be compiled into the cache."""
        return not self.kernels.compiled

    def summary(self) -> str:
        """The start-up log line's text."""
        k = self.kernels
        age = "" if self.process_age_s is None else f", {self.process_age_s:.1f} s since exec"
        return (f"start-up {self.seconds:.1f} s{age}; kernels: {len(k.loaded)} loaded from "
                f"cache, {len(k.compiled)} compiled into it, {len(k.uncached)} not cacheable "
                f"({'warm' if self.warm else 'cold'} cache)")


def process_age_s() -> float | None:
    """Seconds since this process was started (``/proc``), None where unavailable."""
    try:
        stat = Path("/proc/self/stat").read_text()
        start_ticks = int(stat.rsplit(")", 1)[1].split()[19])
        uptime = float(Path("/proc/uptime").read_text().split()[0])
        return max(0.0, uptime - start_ticks / os.sysconf("SC_CLK_TCK"))
    except (OSError, ValueError, IndexError):
        return None


def build_timed(config: ControllerConfig) -> tuple[ControllerCore, StartupReport]:
    """Build the controller core (its warm-up compiles or loads every kernel it runs)."""
    # the key and freshness files first: a controller that cannot authenticate refuses to
    # start before it spends its start-up on compiling
    auth = controller_node(config)
    before = kernel_census()
    t0 = time.perf_counter()
    core = ControllerCore(config, auth=auth)
    seconds = time.perf_counter() - t0
    return core, StartupReport(seconds, kernel_census().minus(before), process_age_s())
