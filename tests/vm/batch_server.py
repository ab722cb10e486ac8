"""The fork server of a guest batch (``forkserver.py``): what it imports once for the
controller and emulator processes it forks, and its start and stop around the batch's
cases (``guest_cases.py``)."""

from __future__ import annotations

import importlib
import importlib.util
import os
import signal
import tempfile
from collections.abc import Sequence

import forkserver

__all__ = ["PRELOAD", "start", "stop"]

#: what the fork server imports once for the controller and emulator processes it forks
#: (``firmware-py run`` and ``hil-bench emulate`` of every drive family): anything left
#: out is imported by the child itself, only slower
PRELOAD = (
    # filterpy through the estimator's import of it, which leaves scipy.stats out
    "numpy", "numba", "firmware_py.estimation.filterpy_base", "cantools",
    "can.interfaces.socketcan",
    "can_protocol", "can_protocol.shell", "can_protocol.recording", "can_protocol.secoc.node",
    "can_protocol.odrive", "can_protocol.moteus", "can_protocol.cubemars",
    "firmware_py.cli", "firmware_py.runtime.process", "firmware_py.runtime.loop",
    "firmware_py.runtime.core", "firmware_py.runtime.lockstep", "firmware_py.runtime.build",
    "firmware_py.runtime.supervisor", "firmware_py.control.registry",
    "firmware_py.estimation.estimator", "firmware_py.drives.odrive", "firmware_py.drives.moteus",
    "firmware_py.drives.cubemars", "firmware_py.drives.sphere",
    "hil_bench.cli.main", "hil_bench.cli.emulate", "hil_bench.hil.emulate",
    "hil_bench.emulator.core", "hil_bench.emulator.lockstep", "hil_bench.emulator.factory",
    "hil_bench.emulator.odrive", "hil_bench.emulator.moteus", "hil_bench.emulator.cubemars",
    "hil_bench.emulator.sphere", "hil_bench.scenario",
)


def start(cases: Sequence[str], process_cases: Sequence[str], shares: bool) -> int | None:
    """With ``$VMCAN_FORK_SERVER`` = 1 and one of ``process_cases`` among ``cases``: the
    fork server, forked off before any thread, its socket in ``$VMCAN_FORKSERVER`` for
    :func:`forkserver.spawn`; its pid (None: no server). ``shares``: this process imports
    :data:`PRELOAD` first, and the server inherits it."""
    if os.environ.get("VMCAN_FORK_SERVER") != "1" or not set(cases) & set(process_cases):
        return None
    if shares:
        for name in PRELOAD:
            try:
                importlib.import_module(name)
            except Exception:  # noqa: BLE001 - the case that needs it reports it
                pass
    path = os.path.join(tempfile.mkdtemp(prefix="vmcan-fork-"), "server.sock")
    origin = importlib.util.find_spec("firmware_py").origin
    print(f"forkserver: firmware_py from {origin}", flush=True)
    pid = forkserver.start(path, PRELOAD)
    os.environ[forkserver.ENV] = path
    return pid


def stop(pid: int | None) -> None:
    """Stop the server :func:`start` started (nothing for None)."""
    if pid is None:
        return
    os.environ.pop(forkserver.ENV, None)
    os.kill(pid, signal.SIGTERM)
    os.waitpid(pid, 0)
