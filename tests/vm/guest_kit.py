"""Registry and helpers shared by the in-guest SocketCAN cases (``guest_cases.py``,
``guest_runtime.py``): each case is a function returning plain data for the host tests."""

from __future__ import annotations

import subprocess
import time
from collections.abc import Callable

import can

CHANNEL = "vcan0"
#: candump writing a log (-L) with a socket receive buffer for a whole run (-r; as root it
#: is set past rmem_max): with the default 208 KiB it dropped frames when a fast lock-step
#: pair outran it on a loaded machine (the processes' own records were bit-identical)
CANDUMP_LOG = ("candump", "-L", "-r", str(8 << 20))
CASES: dict[str, Callable[[], dict]] = {}
BUDGET_S: dict[str, int] = {}


def case(fn: Callable[[], dict] | None = None, *, budget_s: int = 60):
    """Register a case; ``budget_s`` is its wall-time limit in the guest."""

    def register(f: Callable[[], dict]) -> Callable[[], dict]:
        name = f.__name__.removeprefix("case_")
        CASES[name] = f
        BUDGET_S[name] = budget_s
        return f

    return register(fn) if fn is not None else register


def bus(**kwargs) -> can.BusABC:
    return can.Bus(interface="socketcan", channel=CHANNEL, ignore_config=True, **kwargs)


def sh(*argv: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(argv, capture_output=True, text=True, check=False)


def drain(b: can.BusABC, quiet_s: float = 0.2, limit_s: float = 5.0) -> list[can.Message]:
    """Receive until the bus is quiet for ``quiet_s``."""
    got: list[can.Message] = []
    end = time.monotonic() + limit_s
    while time.monotonic() < end:
        msg = b.recv(timeout=quiet_s)
        if msg is None:
            break
        got.append(msg)
    return got


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    if not ordered:
        return float("nan")
    return ordered[min(len(ordered) - 1, int(round(q / 100 * (len(ordered) - 1))))]
