"""``firmware-py`` at its edges, as a user meets them in a shell: numbers that make no
sense, Ctrl-C while starting or while driving, no terminal, no SocketCAN, an output
folder that does not exist. One clear line, a safe robot, nothing lost, no traceback."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hil_bench.scenario import scenario_path

ROOT = Path(__file__).resolve().parents[2]
FIRMWARE = [sys.executable, "-m", "firmware_py.cli"]


def _env(tmp_path: Path) -> dict[str, str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT), XDG_RUNTIME_DIR=str(tmp_path / "run"))
    (tmp_path / "run").mkdir(mode=0o700, exist_ok=True)
    return env


def _run(args: list[str], tmp_path: Path, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([*FIRMWARE, *args], cwd=tmp_path, env=_env(tmp_path),
                          stdin=subprocess.DEVNULL, capture_output=True, text=True,
                          timeout=timeout)


def _one_error_line(proc: subprocess.CompletedProcess, *names: str) -> str:
    assert "Traceback" not in proc.stderr + proc.stdout, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if "error" in ln.lower()]
    assert len(lines) == 1, proc.stderr
    for name in names:
        assert name in lines[0], lines[0]
    return lines[0]


@pytest.mark.parametrize("value", ["nan", "-1", "inf", "0"])
def test_run_refuses_a_duration_that_is_not_a_positive_time(tmp_path: Path, value: str) -> None:
    proc = _run(["run", "--config", str(scenario_path("hil_demo")), "--interface", "virtual",
                 "--duration", value], tmp_path)
    assert proc.returncode == 2
    _one_error_line(proc, "--duration", repr(value))


def test_record_into_a_missing_folder_is_refused_and_nothing_is_created(tmp_path: Path) -> None:
    for target in (tmp_path / "nonexist" / "x.log", Path("/nonexist-sphere-hil/x.log")):
        proc = _run(["run", "--config", str(scenario_path("hil_demo")), "--interface",
                     "virtual", "--record", str(target), "--duration", "1"], tmp_path)
        assert proc.returncode == 2
        _one_error_line(proc, f"no such directory: {target.parent}")
        assert not target.parent.exists()


@pytest.mark.parametrize("after_s", [0.8, 2.0])
def test_ctrl_c_while_the_controller_starts_exits_cleanly(tmp_path: Path, after_s: float) -> None:
    proc = subprocess.Popen([*FIRMWARE, "run", "--config", str(scenario_path("hil_demo")),
                             "--interface", "virtual", "--realtime", "--duration", "30"],
                            cwd=tmp_path, env=_env(tmp_path), stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(after_s)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert "Traceback" not in out + err, err
    # start-up cut short: 130, or the interpreter's own end by SIGINT (which the shell
    # shows as 130 too: Python re-raises it when the interrupt passed through C code it
    # ran with PyRun, e.g. during an import); the loop had started: 0 (it stops on SIGINT)
    assert proc.returncode in (0, 130, -signal.SIGINT), err
    if proc.returncode != 0:
        assert err.strip().splitlines()[-1] == "firmware-py: interrupted"


def test_ctrl_c_during_command_drive_stops_the_robot_and_keeps_the_counter(
        tmp_path: Path) -> None:
    env = _env(tmp_path)
    proc = subprocess.Popen([*FIRMWARE, "command", "drive", "--vx", "0.2", "--for", "5",
                             "--interface", "virtual", "--channel", "drive-int"],
                            cwd=tmp_path, env=env, stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    counters = tmp_path / "run" / "sphere-hil" / "operator.json"
    time.sleep(2.0)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    assert "Traceback" not in out + err, err
    line = err.strip().splitlines()[-1]
    assert line.startswith("firmware-py: interrupted: sent ") and "of 100 setpoint frames, " \
        "then a zero setpoint" in line, line
    sent = int(line.split("sent ")[1].split(" of")[0])
    assert 1 <= sent < 100
    assert json.loads(counters.read_text()) == {"setpoint": (sent + 1) % 16}


def test_teleop_without_a_terminal_is_one_line(tmp_path: Path) -> None:
    proc = _run(["teleop", "--interface", "virtual"], tmp_path)
    assert proc.returncode == 2
    _one_error_line(proc, "teleop", "terminal")


def test_a_kernel_without_socketcan_is_named_with_what_to_do(tmp_path: Path) -> None:
    proc = _run(["command", "arm", "--interface", "socketcan", "--channel", "nocan7"],
                tmp_path)
    assert proc.returncode == 2
    line = _one_error_line(proc, "socketcan channel 'nocan7'")
    # no SocketCAN in this kernel (EAFNOSUPPORT), or no interface of that name (ENODEV)
    assert ("modprobe" in line and "hil-bench vm run" in line) or "no such CAN interface" in line
    assert "ip link add dev nocan7 type vcan" in line
