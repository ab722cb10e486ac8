"""The fork server of a guest batch (``forkserver.py``): what it imports once for the
controller and emulator processes it forks, and its start and stop around the batch's
cases (``guest_cases.py``)."""

from __future__ import annotations

import importlib.util
import os
import signal
import tempfile
from collections.abc import Sequence

import forkserver

__all__ = ["PRELOAD", "load_drive_families", "start", "stop", "warm_numba"]

#: what the fork server imports once for the controller and emulator processes it forks
#: (``firmware-py run`` and ``hil-bench emulate`` of every drive family, the subcommand
#: modules their parsers import, the laws their configs name), and last numba's CPU target
#: (:func:`warm_numba`): anything left out is imported by each child itself, only slower
PRELOAD = (
    # filterpy through the estimator's import of it, which leaves scipy.stats out
    "numpy", "numba", "firmware_py.estimation.filterpy_base", "cantools",
    "can.interfaces.socketcan", "msgpack",
    "can_protocol", "can_protocol.shell", "can_protocol.recording", "can_protocol.secoc.node",
    "can_protocol.odrive", "can_protocol.moteus", "can_protocol.cubemars",
    "can_protocol.dispatch", "can_protocol.receiver", "can_protocol.sender",
    "can_protocol.routing",
    "firmware_py.cli", "firmware_py.runtime.process", "firmware_py.runtime.loop",
    "firmware_py.runtime.core", "firmware_py.runtime.lockstep", "firmware_py.runtime.build",
    "firmware_py.runtime.supervisor", "firmware_py.runtime.operator",
    "firmware_py.runtime.counters", "firmware_py.control.registry",
    "firmware_py.control.ball_robot", "firmware_py.estimation.estimator",
    "firmware_py.drives.odrive", "firmware_py.drives.moteus", "firmware_py.drives.cubemars",
    "firmware_py.drives.sphere", "firmware_py.foxglove.cli", "firmware_py.monitor.cli",
    "firmware_py.keys_cli",
    "hil_bench.cli.main", "hil_bench.cli.emulate", "hil_bench.cli.arm64",
    "hil_bench.cli.campaign", "hil_bench.cli.demo", "hil_bench.cli.replay",
    "hil_bench.cli.reproduce", "hil_bench.cli.study", "hil_bench.cli.trace", "hil_bench.cli.vm",
    "hil_bench.hil.emulate", "hil_bench.emulator.core", "hil_bench.emulator.lockstep",
    "hil_bench.emulator.factory", "hil_bench.emulator.motors", "hil_bench.emulator.odrive",
    "hil_bench.emulator.moteus", "hil_bench.emulator.cubemars", "hil_bench.emulator.sphere",
    "hil_bench.scenario",
    "batch_server:load_drive_families", "batch_server:warm_numba",
)


def load_drive_families() -> None:
    """Import the controller side, ``[drives]`` schema and emulator of every drive family
    the registry names (each family's modules are imported when a config names it)."""
    from can_protocol import families

    for name in families.names():
        for part in ("controller", "config", "emulator"):
            families.entry(name).load(part)


def warm_numba() -> None:
    """Build numba's CPU target (its typing and lowering registries, about 90 modules):
    the first kernel a process loads from the cache does it otherwise, in every child."""
    from numba.core.registry import cpu_target

    cpu_target.target_context.refresh()
    cpu_target.typing_context.refresh()


def start(cases: Sequence[str], process_cases: Sequence[str], shares: bool) -> int | None:
    """With ``$VMCAN_FORK_SERVER`` = 1 and one of ``process_cases`` among ``cases``: the
    fork server, forked off before any thread, its socket in ``$VMCAN_FORKSERVER`` for
    :func:`forkserver.spawn`; its pid (None: no server). ``shares``: this process imports
    :data:`PRELOAD` first, and the server inherits it."""
    if os.environ.get("VMCAN_FORK_SERVER") != "1" or not set(cases) & set(process_cases):
        return None
    if shares:
        forkserver.run_preloads(PRELOAD)   # what failed, the server reports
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
