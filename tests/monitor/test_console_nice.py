"""The console lowers its own CPU priority at start (``firmware-py monitor --nice``), for
all its threads; each case in a child process, so that pytest's own priority stays."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from can_protocol.hardening import lower_priority
from tests.monitor.helpers import synthetic_trace

# the console started from the command line with its screen replaced by a probe that
# reads the niceness of every thread of the process (the Notifier's, the trace feeder's)
_PROBE = textwrap.dedent("""
    import json, os, sys
    from firmware_py.monitor import app

    def run(self):
        tids = [int(t) for t in os.listdir("/proc/self/task")]
        print(json.dumps({"title": self.source,
                          "threads": [os.getpriority(os.PRIO_PROCESS, t) for t in tids]}))

    app.MonitorApp.run = run
    from firmware_py.monitor import cli as monitor_cli
    monitor_cli._terminal = lambda: True         # the probe runs without a terminal
    from firmware_py.cli import main
    sys.exit(main(sys.argv[1:]))
""")


def _console(*args: str, preexec=None) -> dict:
    out = subprocess.run([sys.executable, "-c", _PROBE, "-v", "monitor", *args],
                         capture_output=True, text=True, timeout=60, check=True,
                         preexec_fn=preexec)
    row = json.loads(out.stdout.strip().splitlines()[-1])
    row["log"] = out.stderr
    return row


def test_the_console_runs_at_nice_10_by_default_in_all_its_threads(tmp_path) -> None:
    if os.getpriority(os.PRIO_PROCESS, 0) > 0:
        pytest.skip("this test process runs niced already")
    path = tmp_path / "run.log"
    synthetic_trace(path, 2.0)
    row = _console("--trace", str(path))
    assert len(row["threads"]) >= 2                 # the main thread and the feeder's
    assert row["threads"] == [10] * len(row["threads"])
    assert "console at nice 10" in row["log"]
    assert row["title"].endswith("· nice 10")


def test_nice_0_keeps_the_priority_and_a_niced_console_stays_niced(tmp_path) -> None:
    if os.getpriority(os.PRIO_PROCESS, 0) > 0:
        pytest.skip("this test process runs niced already")
    path = tmp_path / "run.log"
    synthetic_trace(path, 2.0)
    assert set(_console("--trace", str(path), "--nice", "0")["threads"]) == {0}
    # started under `nice -n 15`: --nice 10 does not raise it back
    niced = _console("--trace", str(path), preexec=lambda: os.nice(15))
    assert set(niced["threads"]) == {15}
    assert "console at nice 15" in niced["log"]


def test_lower_priority_refuses_a_value_outside_0_19() -> None:
    with pytest.raises(ValueError, match=r"nice must be in \[0, 19\], got -1"):
        lower_priority(-1)
    with pytest.raises(ValueError, match="got 20"):
        lower_priority(20)


def test_the_benchmarks_fifo_scenario_loads_with_the_deployments_priority(tmp_path) -> None:
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
    from bench_monitor import _with_fifo

    from firmware_py.control.registry import load_controller_config
    from hil_bench.hil.setup import DEFAULT_SCENARIO_PATH

    path = tmp_path / "fifo.toml"
    path.write_text(_with_fifo(DEFAULT_SCENARIO_PATH.read_text(), 80))
    assert load_controller_config(path).runtime.sched_fifo_priority == 80
