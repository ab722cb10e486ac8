"""The command-line tools, in process: ``hil-bench trace ...`` and ``hil-bench replay ...``."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import pytest

from hil_bench.cli import main as cli_main
from hil_bench.cli.main import SUBCOMMANDS

DATA = Path(__file__).resolve().parents[1] / "data" / "traces"


def test_trace_and_replay_are_registered() -> None:
    assert "trace" in SUBCOMMANDS and "replay" in SUBCOMMANDS


def test_summary_table_and_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli_main.main(["trace", "summary", str(DATA / "corrupt.log")]) == 0
    out = capsys.readouterr()
    assert "Encoder_M0" in out.out and "line 2: truncated" in out.err
    assert cli_main.main(["trace", "summary", "--json", str(DATA / "candump_L.log")]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["frames"] == 22 and summary["error_frames"] == 1
    assert summary["e2e_rejections"] == {}  # the sample is the protocol encoder's output
    steps = {x["name"]: x for x in summary["ids"]}["Step"]
    assert steps["count"] == 2 and steps["median_period_s"] == pytest.approx(0.002001, abs=1e-6)


def test_decode_and_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "d.csv"
    assert cli_main.main(["trace", "decode", str(DATA / "python_can.blf"), "--out",
                          str(out)]) == 0
    assert out.read_text().splitlines()[0].startswith("time,channel,direction,id,message")
    png = tmp_path / "p.png"
    assert cli_main.main(["trace", "plot", str(DATA / "candump_L.log"), "--signals",
                          "GyroX", "--out", str(png)]) == 0
    assert png.stat().st_size > 1000
    assert cli_main.main(["trace", "plot", str(DATA / "candump_L.log"), "--signals",
                          "Torque", "--out", str(png)]) == 2
    assert "ambiguous" in capsys.readouterr().err


def test_missing_file_is_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli_main.main(["trace", "summary", str(DATA / "nope.log")]) == 2
    assert "no such trace file" in capsys.readouterr().err


def test_replay_needs_one_target(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli_main.main(["replay", str(DATA / "candump_L.log")]) == 2
    assert "exactly one of --config or --to-bus" in capsys.readouterr().err


def test_replay_cli_bit_exact_then_diverged(lockstep_trace: tuple[Path, Path],
                                           capsys: pytest.CaptureFixture[str],
                                           caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.CRITICAL, logger="firmware_py")
    trace, scenario = lockstep_trace
    assert cli_main.main(["replay", str(trace), "--config", str(scenario)]) == 0
    assert "BIT-EXACT" in capsys.readouterr().out
    assert cli_main.main(["replay", str(trace), "--config", str(scenario), "--set",
                          "law.gains.kw=4.5", "--json"]) == 1
    result = json.loads(capsys.readouterr().out)
    assert result["bit_exact"] is False and result["first"]["message"].startswith("TorqueCmd")


def test_replay_to_a_virtual_bus(capsys: pytest.CaptureFixture[str]) -> None:
    import uuid

    import can

    channel = f"cli-{uuid.uuid4().hex}"
    listener = can.Bus(interface="virtual", channel=channel, ignore_config=True)
    try:
        status = cli_main.main(["replay", str(DATA / "python_can.log"), "--to-bus",
                                "--interface", "virtual", "--channel", channel, "--speed", "10",
                                "--loop", "2", "--exclude-sender", "Controller"])
        got = []
        while (msg := listener.recv(timeout=0.2)) is not None:
            got.append(msg.arbitration_id)
    finally:
        listener.shutdown()
    assert status == 0
    stats = json.loads(capsys.readouterr().out)
    # 12 frames, of which the controller sent 3 (two torques, step-done): 9 per loop
    assert stats["sent"] == 18 and stats["loops"] == 2
    assert got[:9] == [0x0C2, 0x0C3, 0x104, 0x144, 0x1C5, 0x0C2, 0x0C3, 0x12345678, 0x123]
    assert got[9:] == got[:9]


@pytest.fixture(scope="module")
def demo_config(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("cfg") / "hil_demo.toml"
    assert cli_main.main(["demo", "--dump-config", str(path)]) == 0
    return path


def test_record_max_bytes_rotates_the_recordings_of_both_processes(
        demo_config: Path, tmp_path: Path) -> None:
    """A lock-step run of ``firmware-py run`` against ``hil-bench emulate``, both recording
    with rotation: the parts are cut at the size and together hold every frame."""
    import threading
    import uuid

    from firmware_py import cli as firmware_cli
    from hil_bench.hil.run import torque_frames
    from hil_bench.trace.decode import decode_trace, load_dbc
    from hil_bench.trace.readers import read_traces, rotated_parts

    max_bytes = 16 * 1024
    channel = f"rot-{uuid.uuid4().hex}"
    ctrl_log, emu_asc = tmp_path / "controller.log", tmp_path / "emulator.asc"
    codes: dict[str, int] = {}

    def controller() -> None:
        codes["ctrl"] = firmware_cli.main(
            ["run", "--config", str(demo_config), "--interface", "virtual", "--channel",
             channel, "--lockstep", "--record", str(ctrl_log), "--record-max-bytes", "16K",
             "--idle-timeout", "5"])

    th = threading.Thread(target=controller)
    th.start()
    codes["emu"] = cli_main.main(
        ["emulate", "--config", str(demo_config), "--interface", "virtual", "--channel",
         channel, "--lockstep", "--duration", "0.3", "--record", str(emu_asc),
         "--record-max-bytes", "16KiB", "--timeout", "30",
         "--startup-timeout", "600"])
    th.join(timeout=60)  # the controller stops 5 s after the last step
    assert codes == {"ctrl": 0, "emu": 0}

    db = load_dbc()
    joined = {}
    for current in (ctrl_log, emu_asc):
        parts = rotated_parts(current)
        assert len(parts) >= 3 and parts[-1] == current, parts
        sizes = [p.stat().st_size for p in parts]
        # the logger rolls over before the frame that would start at or past the size
        assert all(max_bytes <= s < max_bytes + 200 for s in sizes[:-1]), sizes
        assert 0 < sizes[-1] < max_bytes + 200
        trace = read_traces(parts)
        assert not trace.issues, trace.issues[:3]
        joined[current.suffix] = trace
        # no frame lost or doubled at a cut: the step indices run on without a hole
        steps = decode_trace(trace, db)["Step"].signals["StepIndex"]
        assert steps.size > 150
        assert (steps == steps[0] + np.arange(steps.size)).all()
    ctrl, emu = joined[".log"], joined[".asc"]
    ctrl_torques = torque_frames([ctrl.message(i) for i in range(len(ctrl))])
    emu_torques = torque_frames([emu.message(i) for i in range(len(emu))])
    # the controller also logs its zero-torque shutdown, sent after the emulator stopped
    assert len(emu_torques) > 300 and ctrl_torques[:len(emu_torques)] == emu_torques


@pytest.mark.parametrize("value, message", [
    ("10X", "not a size: '10X'"), ("1.5M", "not a size"), ("0", "size must be positive"),
    ("100", "'100' is below the smallest rotation size, 1024 bytes")])
def test_a_bad_record_max_bytes_is_a_usage_error(demo_config: Path, value: str, message: str,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    from firmware_py import cli as firmware_cli

    for main, argv in ((firmware_cli.main, ["run"]), (cli_main.main, ["emulate"])):
        with pytest.raises(SystemExit) as exc:
            main(argv + ["--config", str(demo_config), "--interface", "virtual", "--channel",
                         "unused", "--record", "x.log", "--record-max-bytes", value])
        assert exc.value.code == 2
        err = capsys.readouterr().err
        assert "argument --record-max-bytes: " + message in err, err


def test_record_max_bytes_needs_record(demo_config: Path,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    from firmware_py import cli as firmware_cli

    assert firmware_cli.main(["run", "--config", str(demo_config), "--interface", "virtual",
                              "--channel", "unused", "--record-max-bytes", "1M"]) == 2
    assert "--record-max-bytes needs --record" in capsys.readouterr().err
    assert cli_main.main(["emulate", "--config", str(demo_config), "--interface", "virtual",
                          "--channel", "unused", "--record-max-bytes", "1M"]) == 2
    assert "--record-max-bytes needs --record" in capsys.readouterr().err


def test_an_unknown_record_suffix_is_a_clear_error(demo_config: Path, tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    from firmware_py import cli as firmware_cli

    for main, argv in ((firmware_cli.main, ["run"]), (cli_main.main, ["emulate"])):
        assert main(argv + ["--config", str(demo_config), "--interface", "virtual",
                            "--channel", "unused", "--record", str(tmp_path / "x.txt"),
                            "--duration", "0.1"]) == 2
        assert "unknown suffix '.txt'" in capsys.readouterr().err


@pytest.mark.parametrize("speed", ["0", "-1", "nan", "inf"])
def test_replay_to_bus_refuses_a_speed_that_is_not_positive(
        speed: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        cli_main.main(["replay", str(DATA / "python_can.log"), "--to-bus", "--speed", speed])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert f"argument --speed: '{speed}': must be a number > 0" in err and "Traceback" not in err


def test_replay_to_a_bus_that_does_not_open_names_interface_and_channel(
        capsys: pytest.CaptureFixture[str]) -> None:
    """No such device, or no CAN in the kernel at all: one line, exit 2."""
    assert cli_main.main(["replay", str(DATA / "python_can.log"), "--to-bus", "--interface",
                          "socketcan", "--channel", "can9"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("hil-bench replay: cannot open socketcan channel can9:")
    assert "\n" not in err


def test_nothing_compared_is_not_a_verdict() -> None:
    from hil_bench.trace.replay import ReplayResult
    from hil_bench.trace.replay_report import format_replay

    empty = ReplayResult(mode="lockstep", extra=3)
    assert empty.recorded == 0 and not empty.bit_exact
    assert format_replay(empty).startswith("replay (lockstep): NOTHING COMPARED")
    assert format_replay(ReplayResult(mode="lockstep", missing=1)).startswith(
        "replay (lockstep): DIVERGED")
