"""The console scripts, called in-process (``main(argv)``) on python-can's virtual bus."""

from __future__ import annotations

import json
from pathlib import Path

import can
import pytest

from firmware_py import cli as firmware_cli
from hil_bench.cli import main as bench_cli
from hil_bench.hil.run import run_hil, torque_frames
from hil_bench.hil.setup import default_scenario
from tests.cli_pair import run_cli_pair


@pytest.fixture(scope="module")
def config_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("cfg") / "hil_demo.toml"
    assert bench_cli.main(["demo", "--dump-config", str(path)]) == 0
    return path


def test_controller_and_emulator_processes_match_the_in_process_run(
        config_file: Path, tmp_path: Path) -> None:
    channel = "cli-lockstep"
    ctrl_log, emu_log = run_cli_pair(config_file, channel, tmp_path)
    recorded = torque_frames(list(can.LogReader(str(emu_log))))
    reference = torque_frames(run_hil(default_scenario(), duration_s=0.4, noise=True,
                                      keep_frames=True).frames)
    assert len(recorded) >= 400
    assert recorded[:len(reference)] == reference[:len(recorded)]
    assert torque_frames(list(can.LogReader(str(ctrl_log))))[:len(recorded)] == recorded


def test_demo_writes_its_report(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "report"
    assert bench_cli.main(["demo", "--out", str(out), "--duration", "1.0"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["completed"] and metrics["law"] == "ball_robot"
    assert metrics["mode"] == "lockstep" and metrics["duration_s"] == pytest.approx(1.0)
    for name in metrics["figures"]:
        assert (out / name).stat().st_size > 1000
    assert "HIL demo report" in (out / "report.md").read_text()
    frames = list(can.LogReader(str(out / "trace.log")))
    assert len(frames) > 4000
    assert json.loads(capsys.readouterr().out)["completed"] is True


def test_bad_config_is_a_clear_error(config_file: Path, tmp_path: Path,
                                     capsys: pytest.CaptureFixture) -> None:
    bad = tmp_path / "bad.toml"
    text = config_file.read_text()
    assert "rate_hz = 500.0" in text
    bad.write_text(text.replace("rate_hz = 500.0", "rate_hz = -5.0"))
    assert firmware_cli.main(["run", "--config", str(bad), "--interface", "virtual",
                              "--channel", "x"]) == 2
    assert "runtime.rate_hz" in capsys.readouterr().err
    assert bench_cli.main(["emulate", "--config", str(tmp_path / "missing.toml"),
                           "--interface", "virtual", "--channel", "x"]) == 2
    assert "no such config file" in capsys.readouterr().err


@pytest.mark.slow
def test_realtime_demo_reports_its_controller_loop(tmp_path: Path) -> None:
    """A real-time demo's metrics and report carry the controller loop's figures (jitter,
    compute, CPU per period, overruns); a lock-step one's have none (its loop is the
    bench's steps)."""
    out = tmp_path / "rt"
    assert bench_cli.main(["demo", "--realtime", "--no-auth", "--out", str(out),
                           "--duration", "1.0"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    loop = metrics["loop"]
    assert metrics["mode"] == "realtime" and loop["ticks"] > 300
    assert 0 < loop["compute_p50_us"] <= loop["compute_p99_us"]
    assert loop["cpu_p50_us"] > 0 and loop["cpu_mean_us"] > 0
    assert "controller loop (last 2000 periods)" in (out / "report.md").read_text()
    lockstep = tmp_path / "ls"
    assert bench_cli.main(["demo", "--no-auth", "--out", str(lockstep), "--duration",
                           "0.2"]) == 0
    assert "loop" not in json.loads((lockstep / "metrics.json").read_text())
