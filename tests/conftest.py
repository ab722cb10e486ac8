"""Suite-wide guard: no test may leave the test process under a real-time policy.

The controller's real-time loop hardens its thread (SCHED_FIFO, mlockall). Left behind
in the pytest process, the policy is inherited by every process started afterwards
(QEMU guests, demo subprocesses): on a machine without real-time throttling
(``sched_rt_runtime_us = 1000000``) they then starve everything else, and the suite hangs
instead of failing. The guard puts the process back and fails the test that leaked it.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from can_protocol.hardening import PRIORITY_CAP_ENV, locked_kib, unlock_all

# The shipped demo asks for SCHED_FIFO 50. Spread over the cores, a real-time pair behind
# its deadline on one worker would starve the other worker's tests (no real-time
# throttling here), so the suite's processes run at the default scheduler; the tests of
# the hardening itself lift the cap (tests/runtime/test_hardened.py).
os.environ.setdefault(PRIORITY_CAP_ENV, "0")

# A test command started in the background by a non-interactive shell (how a CI runner or
# a script may start it) has SIGINT ignored, and so would every process a test starts: the
# tests of Ctrl-C need it delivered as in a terminal.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

# pytest-xdist's workers export COLUMNS=80 and LINES=24; a console started in a tmux pane
# by a test would lay itself out for them instead of its pane
if os.environ.get("PYTEST_XDIST_WORKER"):
    for _var in ("COLUMNS", "LINES"):
        os.environ.pop(_var, None)


CHECKOUT = Path(__file__).resolve().parents[1]
PACKAGES = ("can_protocol", "firmware_py", "hil_bench")


def installed_packages(env: dict[str, str] | None = None) -> dict[str, Path]:
    """Where a new process started by a test (a CLI, the SocketCAN guest's cases) imports
    the project's packages from: a child started outside the checkout, with ``env``
    (default: this process's environment)."""
    code = ("import importlib.util as u\n"
            f"for n in {PACKAGES!r}:\n"
            "    s = u.find_spec(n)\n"
            "    print(n, s.origin if s else '')")
    out = subprocess.run([sys.executable, "-c", code], cwd="/", capture_output=True,
                         text=True, timeout=60, check=True, env=env).stdout
    return {name: Path(origin).resolve().parents[1] if origin else Path()
            for name, _, origin in (line.partition(" ") for line in out.splitlines())}


def pytest_sessionstart(session: pytest.Session) -> None:
    # The tests start the installed CLIs and a guest that imports the installed packages:
    # installed from another checkout, they would test that one's code (and the guest,
    # finding no compiled kernels for it, would compile them under emulation for many
    # minutes). Checked once, by the process that runs the session.
    if os.environ.get("PYTEST_XDIST_WORKER"):
        return
    other = {n: p for n, p in installed_packages().items() if p != CHECKOUT}
    if other:
        where = ", ".join(f"{n} from {p or 'nowhere'}" for n, p in sorted(other.items()))
        pytest.exit(f"a process started here imports {where}, not this checkout "
                    f"({CHECKOUT}): install it with `python3 -m pip install -e "
                    f"'.[dev]'` here (or set PYTHONPATH={CHECKOUT})", returncode=4)


@pytest.fixture
def fifo_allowed(monkeypatch: pytest.MonkeyPatch) -> None:
    """Lift the suite's SCHED_FIFO cap for one test (and the processes it starts)."""
    monkeypatch.delenv(PRIORITY_CAP_ENV, raising=False)


@pytest.fixture(autouse=True)
def _no_realtime_policy_left_behind():
    before = (os.sched_getscheduler(0), os.sched_getparam(0), os.sched_getaffinity(0))
    locked_before = locked_kib()
    yield
    leaked = []
    if (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority) != \
            (before[0], before[1].sched_priority):
        leaked.append(f"scheduling policy {os.sched_getscheduler(0)} "
                      f"priority {os.sched_getparam(0).sched_priority}")
        os.sched_setscheduler(0, before[0], before[1])
    if os.sched_getaffinity(0) != before[2]:
        leaked.append(f"CPU affinity {sorted(os.sched_getaffinity(0))}")
        os.sched_setaffinity(0, before[2])
    if locked_kib() > 0 and locked_before == 0:
        leaked.append(f"{locked_kib()} KiB locked (mlockall)")
        unlock_all()
    if leaked:
        pytest.fail("the test left the test process hardened: " + "; ".join(leaked),
                    pytrace=False)


# --- distribution over pytest-xdist's workers (``-n auto --dist loadgroup``) -------------
#
# A test file is one unit, so its module fixtures are built once; the SocketCAN tests
# (tests/vm) are one unit whatever their file, so each guest batch boots once, and they are
# handed out first: they are the longest unit, and the other worker takes the rest meanwhile.

VM_GROUP = "vm"


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if item.get_closest_marker("xdist_group") is not None:
            continue
        in_vm = item.get_closest_marker("vm") is not None
        group = VM_GROUP if in_vm else item.nodeid.split("::", 1)[0]
        item.add_marker(pytest.mark.xdist_group(group))
    items.sort(key=lambda it: it.get_closest_marker("vm") is None)    # stable: vm first
