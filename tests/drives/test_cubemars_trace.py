"""A CubeMars closed-loop run recorded in candump format and replayed into a fresh
controller bit-exact (every frame to each drive compared byte for byte, the enter-motor-
mode frames with them), through the library and ``hil-bench replay``; a change of gains
is seen. The recorded frames decode as the controller meant them: torque commands with
Kp = Kd = 0, replies on the master id, the joint-1 replies wrapping at +12.5 rad."""

from __future__ import annotations

import logging

import pytest

import can_protocol.cubemars as cm
from can_protocol.recording import open_recorder
from firmware_py.runtime.core import ControllerCore
from hil_bench.cli import main as cli_main
from hil_bench.cli.replay import drive_frames
from hil_bench.hil.run import run_hil
from hil_bench.trace.readers import read_trace
from hil_bench.trace.replay import replay_into_controller
from tests.drives.cubemars_helpers import (
    CUBEMARS_TOML,
    NODES,
    commanded_torques,
    cubemars_scenario,
    replies,
    to_drives,
)


@pytest.fixture(autouse=True)
def _quiet(caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.CRITICAL, logger="firmware_py")


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    out = tmp_path_factory.mktemp("cubemars")
    scenario_file = out / "cubemars.toml"
    scenario_file.write_text(CUBEMARS_TOML)
    trace_file = out / "trace.log"
    with open_recorder(trace_file) as recorder:
        res = run_hil(cubemars_scenario(), duration_s=1.0, listener=recorder, keep_frames=True)
    assert res.final_state == "running", res.fault_reason
    return scenario_file, trace_file, res


def test_frames_are_what_the_controller_meant(recorded) -> None:
    _, _, res = recorded
    sent = to_drives(res.frames)
    assert [d for _, n, d in sent if d == cm.ENTER_MOTOR_MODE] == [cm.ENTER_MOTOR_MODE] * 2
    assert all(cm.unpack_command(d, cm.MODELS["AK80-9"]).kp == 0.0
               and cm.unpack_command(d, cm.MODELS["AK80-9"]).kd == 0.0
               for _, _, d in sent if d not in cm.SPECIAL)
    torques = commanded_torques(res.frames)
    assert {n for _, n, _ in torques} == set(NODES)
    assert max(abs(v) for _, _, v in torques) > 0.05
    got = replies(res.frames)
    # one reply per frame to a drive; the last period's are still queued at the end
    assert len(sent) - 2 <= len(got) <= len(sent)
    pos = [r.position for _, r in got if r.motor_id == 10]
    assert max(pos) > 12.0 and min(pos) < -12.0         # joint 1 passes the wrap


def test_replay_is_bit_exact_and_sees_a_change(recorded) -> None:
    _, trace_file, _ = recorded
    trace = read_trace(trace_file)
    core = ControllerCore(cubemars_scenario().controller)
    raw = drive_frames(core)
    assert sorted(f.arbitration_id for f in raw) == list(NODES)
    result = replay_into_controller(trace, core, compare=(), raw_compare=raw)
    assert result.bit_exact, result.first
    per_drive = {n: s["compared"] for n, s in result.per_message.items() if s["compared"]}
    assert sorted(per_drive) == ["cubemars_10", "cubemars_11"]
    assert all(v > 450 for v in per_drive.values()), per_drive
    changed = ControllerCore(cubemars_scenario({"law": {"gains": {"kw": 4.4}}}).controller)
    other = replay_into_controller(trace, changed, compare=(), raw_compare=drive_frames(changed))
    assert other.mismatched > 0 and not other.bit_exact


def test_cli_replay_says_bit_exact(recorded, capsys: pytest.CaptureFixture[str]) -> None:
    scenario_file, trace_file, _ = recorded
    assert cli_main.main(["replay", str(trace_file), "--config", str(scenario_file)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("replay (lockstep): BIT-EXACT"), out
    assert sum(line.strip().startswith("cubemars_") for line in out.splitlines()) == 2, out
