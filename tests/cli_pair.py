"""The controller and the emulator as their two command-line programs (``main(argv)``,
in-process) on one python-can virtual bus, lock-step, each recording its side: what the
CLI tests of the native, ODrive and moteus profiles compare with the in-process run."""

from __future__ import annotations

import threading
from pathlib import Path

from firmware_py import cli as firmware_cli
from hil_bench.cli import main as bench_cli


def run_cli_pair(config: Path, channel: str, out: Path,
                 duration_s: float = 0.4) -> tuple[Path, Path]:
    """Run ``firmware-py run`` (a thread) against ``hil-bench emulate`` with kernel
    filters on; return the (controller, emulator) recordings. Both must exit 0.

    The emulator waits up to 600 s for the controller's first status: a controller that
    compiles its kernels cold on a loaded machine must not leave the emulator to start
    alone (its frames would then differ from the in-process run's)."""
    ctrl_log, emu_log = out / "controller.log", out / "emulator.log"
    codes: dict[str, int] = {}

    def controller() -> None:
        codes["ctrl"] = firmware_cli.main(
            ["run", "--config", str(config), "--interface", "virtual", "--channel", channel,
             "--lockstep", "--record", str(ctrl_log), "--idle-timeout", "2",
             "--kernel-filters"])

    th = threading.Thread(target=controller)
    th.start()
    codes["emu"] = bench_cli.main(
        ["emulate", "--config", str(config), "--interface", "virtual", "--channel",
         channel, "--lockstep", "--duration", str(duration_s), "--record", str(emu_log),
         "--kernel-filters", "--timeout", "30", "--startup-timeout", "600"])
    th.join(timeout=30)
    assert codes == {"ctrl": 0, "emu": 0}
    return ctrl_log, emu_log
