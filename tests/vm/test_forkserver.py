"""The guest batch's fork server, on the host: a forked console script gets its own output,
exit status and signals, as the same command started as a fresh process does."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

HERE = Path(__file__).parent
ROOT = HERE.parents[1]
SCENARIO = ROOT / "hil_bench" / "scenarios" / "ball_robot.toml"


@pytest.fixture
def forkserver(monkeypatch):
    monkeypatch.syspath_prepend(str(HERE))
    import forkserver as module

    return module


@pytest.fixture
def server(forkserver, tmp_path: Path, monkeypatch):
    """A fork server with the two CLIs imported, named in ``$VMCAN_FORKSERVER``.

    Started from a fresh interpreter, as the guest's batch starts it: this test process
    may hold threads of earlier tests (a Dask cluster's), and a fork of a process with
    threads can copy a lock one of them holds, hanging the server's children."""
    path = str(tmp_path / "server.sock")
    code = ("import os, sys; sys.path.insert(0, sys.argv[1]); import forkserver; "
            "pid = forkserver.start(sys.argv[2], ('firmware_py.cli', 'hil_bench.cli.main')); "
            "print('pid', pid, flush=True); os.waitpid(pid, 0)")
    launcher = subprocess.Popen([sys.executable, "-c", code, str(HERE), path],
                                stdout=subprocess.PIPE, text=True)
    # the server's own line (the modules it imported) may come first
    line = ""
    while not line.startswith("pid "):
        line = launcher.stdout.readline()
        assert line, "the fork server's launcher ended without starting it"
    pid = int(line.split()[1])
    monkeypatch.setenv(forkserver.ENV, path)
    yield pid
    os.kill(pid, signal.SIGTERM)
    assert launcher.wait(timeout=60) == 0
    launcher.stdout.close()


def _both(forkserver, argv: list[str], tmp_path: Path, **kw) -> list[tuple[int, str]]:
    """``argv`` forked by the server and as a fresh process: (exit status, output) of each."""
    got = []
    for name, start in (("forked", forkserver.spawn),
                        ("fresh", lambda a, **k: subprocess.Popen(a, **k))):
        out = tmp_path / f"{name}.txt"
        with open(out, "w") as sink:
            proc = start(argv, stdout=sink, stderr=subprocess.STDOUT, **kw)
            rc = proc.wait(timeout=120)
        got.append((rc, out.read_text()))
    return got


def test_a_forked_command_has_the_output_and_status_of_a_fresh_one(forkserver, server,
                                                                   tmp_path: Path) -> None:
    forked, fresh = _both(forkserver, ["firmware-py", "--help"], tmp_path)
    assert forked == fresh and forked[0] == 0 and "usage: firmware-py" in forked[1]
    forked, fresh = _both(forkserver, ["hil-bench", "no-such-command"], tmp_path)
    assert forked == fresh and forked[0] == 2 and "invalid choice" in forked[1]


def test_a_forked_command_is_its_own_process_and_takes_signals(forkserver, server,
                                                               tmp_path: Path) -> None:
    argv = ["firmware-py", "run", "--config", str(SCENARIO), "--interface", "virtual",
            "--channel", "forkserver-test", "--lockstep", "--idle-timeout", "300"]
    statuses = []
    for start in (forkserver.spawn, lambda a, **k: subprocess.Popen(a, **k)):
        with open(tmp_path / "run.txt", "w") as sink:
            proc = start(argv, stdout=sink, stderr=subprocess.STDOUT, cwd=str(ROOT))
            assert proc.pid not in (os.getpid(), server)
            time.sleep(1.0)
            assert proc.poll() is None
            proc.send_signal(signal.SIGKILL)
            statuses.append(proc.wait(timeout=60))
    assert statuses == [-signal.SIGKILL, -signal.SIGKILL]


def test_without_a_server_spawn_is_popen(forkserver, monkeypatch) -> None:
    monkeypatch.delenv(forkserver.ENV, raising=False)
    proc = forkserver.spawn([sys.executable, "-c", "pass"])
    assert isinstance(proc, subprocess.Popen) and proc.wait(timeout=60) == 0


_PRELOAD_PROBE = """
import contextlib, io, sys
sys.path.insert(0, sys.argv[1])
import batch_server, forkserver
for name in batch_server.PRELOAD:
    forkserver.run_preload(name)
before = set(sys.modules)
from firmware_py.cli import main as firmware_main
from firmware_py.control.registry import load_controller_config
from hil_bench.cli.main import main as bench_main
from hil_bench.scenario import load_scenario
for argv, main in ((["run", "--help"], firmware_main), (["emulate", "--help"], bench_main)):
    with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):
        main(argv)
for scenario in sys.argv[2:]:
    load_controller_config(scenario)
    load_scenario(scenario)
print(" ".join(sorted(set(sys.modules) - before)))
print("numba_target_built", "numba.cpython.mathimpl" in before)
"""


def test_the_batch_preload_leaves_the_forked_processes_nothing_to_import() -> None:
    """What the guest's children would import after the fork (each module costs a tenth
    of a second and more under TCG): the two parsers, the four drive profiles' configs and
    laws, and numba's CPU target are all in the server already."""
    scenarios = [ROOT / "hil_bench" / "scenarios" / f"{name}.toml" for name in
                 ("ball_robot", "hil_demo_odrive", "hil_demo_moteus", "hil_demo_cubemars")]
    out = subprocess.run([sys.executable, "-c", _PRELOAD_PROBE, str(HERE), *map(str, scenarios)],
                         capture_output=True, text=True, timeout=300, check=True).stdout
    new, built = out.splitlines()[-2:]
    assert new == "", f"imported after the preload: {new}"
    assert built == "numba_target_built True"
