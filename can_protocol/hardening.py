"""Optional real-time hardening: SCHED_FIFO, mlockall, CPU affinity; and the other side
of it, a lower CPU priority (a nice value) for a process that must yield to the loop.

Each step is tried on its own; one that is not permitted (no CAP_SYS_NICE, no
RLIMIT_MEMLOCK, a CPU that does not exist) is logged as a warning and the process
runs on without it. The list of what was applied is returned for the log.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import logging
import os
from collections.abc import Iterator

__all__ = ["PRIORITY_CAP_ENV", "harden", "hardened", "int_setting", "locked_kib",
           "lower_priority", "priority_cap", "unlock_all"]

log = logging.getLogger(__name__)

_MCL_CURRENT = 1
_MCL_FUTURE = 2
#: The highest SCHED_FIFO priority a process of this machine may take, whatever its
#: configuration asks: 0 keeps every process at the default scheduler. For a computer
#: that is not the robot's and runs other work beside (a test run spread over its cores,
#: where a real-time process behind its deadline would starve the rest: with the kernel's
#: real-time throttling off, ``sched_rt_runtime_us = 1000000``, nothing else would run).
PRIORITY_CAP_ENV = "SPHERE_HIL_SCHED_FIFO_MAX"


def _libc() -> ctypes.CDLL:
    return ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)


def _mlockall() -> None:
    libc = _libc()
    if libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) != 0:
        err = ctypes.get_errno()
        raise OSError(err, os.strerror(err))


def priority_cap() -> int | None:
    """``$SPHERE_HIL_SCHED_FIFO_MAX`` as a priority (0..99), or None when it is not set."""
    return int_setting(PRIORITY_CAP_ENV, 0, 99)


def int_setting(name: str, low: int, high: int) -> int | None:
    """The environment variable ``name`` as an integer in ``low..high``, None when unset
    or empty; ValueError naming it when it is something else."""
    raw = os.environ.get(name, "").strip()
    if not raw:
        return None
    try:
        value = int(raw)
    except ValueError:
        raise ValueError(f"{name} must be an integer {low}..{high}, got {raw!r}") from None
    if not low <= value <= high:
        raise ValueError(f"{name} must be {low}..{high}, got {value}")
    return value


def harden(sched_fifo_priority: int = 0, mlockall: bool = False,
           cpu_affinity: tuple[int, ...] = ()) -> list[str]:
    """Apply what is asked and permitted; return what was applied, e.g. ``["fifo:80"]``.

    The SCHED_FIFO priority is capped by ``$SPHERE_HIL_SCHED_FIFO_MAX`` where it is set
    (0, or a value that is no priority: not applied; said in the log)."""
    applied: list[str] = []
    try:
        cap = priority_cap()
    except ValueError as exc:           # on the safe side for a shared machine
        log.warning("%s; SCHED_FIFO not applied", exc)
        cap = 0
    if cap is not None and sched_fifo_priority > cap:
        log.info("SCHED_FIFO %d capped to %d by %s%s", sched_fifo_priority, cap,
                 PRIORITY_CAP_ENV, " (the default scheduler)" if cap == 0 else "")
        sched_fifo_priority = cap
    if cpu_affinity:
        try:
            os.sched_setaffinity(0, set(cpu_affinity))
            applied.append(f"affinity:{','.join(map(str, cpu_affinity))}")
        except (OSError, ValueError) as exc:
            log.warning("CPU affinity %s not applied (%s); running unpinned", cpu_affinity, exc)
    if mlockall:
        try:
            _mlockall()
            applied.append("mlockall")
        except OSError as exc:
            log.warning("mlockall not applied (%s); page faults may add latency", exc)
    if sched_fifo_priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(sched_fifo_priority))
            applied.append(f"fifo:{sched_fifo_priority}")
        except (OSError, AttributeError) as exc:
            log.warning("SCHED_FIFO %d not applied (%s); running under the default scheduler",
                        sched_fifo_priority, exc)
    return applied


@contextlib.contextmanager
def hardened(sched_fifo_priority: int = 0, mlockall: bool = False,
             cpu_affinity: tuple[int, ...] = ()) -> Iterator[list[str]]:
    """:func:`harden` the calling thread for the ``with`` block, then put its scheduling
    policy, CPU affinity and memory locking back as they were; yields what was applied.

    Threads started inside the block inherit the policy and the affinity (Linux threads
    are created with the creator's), so a process that runs its real-time threads in the
    block and its plots and reports after it (the in-process demo) is hardened only while
    it is driven.
    """
    policy = os.sched_getscheduler(0)
    param = os.sched_getparam(0)
    affinity = os.sched_getaffinity(0)
    applied = harden(sched_fifo_priority, mlockall, cpu_affinity)
    try:
        yield applied
    finally:
        with contextlib.suppress(OSError):
            os.sched_setscheduler(0, policy, param)
        with contextlib.suppress(OSError):
            os.sched_setaffinity(0, affinity)
        if "mlockall" in applied:
            unlock_all()


def unlock_all() -> None:
    """Undo ``mlockall``: the process's pages may be paged out again."""
    _libc().munlockall()


def locked_kib() -> int:
    """The process's locked memory [KiB] (``VmLck`` of /proc/self/status; 0 where unknown)."""
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("VmLck:"):
                    return int(line.split()[1])
    except OSError:
        pass
    return 0


def _threads() -> list[int]:
    """This process's thread ids (Linux: /proc/self/task), or [0] for the caller alone."""
    try:
        return [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        return [0]


def lower_priority(nice: int) -> int:
    """Run the calling process at niceness ``nice`` (0..19) or lower priority; the niceness now.

    Linux keeps a nice value per thread (``setpriority(PRIO_PROCESS, tid)``) and a new
    thread inherits its creator's, so every thread the process has already (numpy's
    OpenBLAS pool) is reniced, and the ones it starts later inherit the value. It never
    raises a priority: a process already nicer than ``nice`` (started under
    ``nice -n 15``) stays as it is, and 0 changes nothing. Lowering one's own priority is
    always permitted; should it fail anyway, a warning says so and the process runs on.
    """
    if not 0 <= nice <= 19:
        raise ValueError(f"nice must be in [0, 19], got {nice!r}")
    for tid in _threads():
        try:
            if nice > os.getpriority(os.PRIO_PROCESS, tid):
                os.setpriority(os.PRIO_PROCESS, tid, nice)
        except ProcessLookupError:
            continue                        # a thread that ended meanwhile
        except OSError as exc:
            log.warning("nice %d not applied to thread %d (%s)", nice, tid, exc)
    return os.getpriority(os.PRIO_PROCESS, 0)
