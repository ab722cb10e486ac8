"""Replay of a run with ODrive or moteus drives: every drive family's command frames are
compared (each family names them, ``DriveFamily.command_frames``), through the library
and through ``hil-bench replay``, bit-exact, and a change of gains is seen."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest

import can_protocol.odrive as od
from can_protocol.recording import open_recorder
from firmware_py.drives import family_class
from firmware_py.runtime.core import ControllerCore
from hil_bench.cli import main as cli_main
from hil_bench.cli.replay import drive_frames
from hil_bench.hil.run import run_hil
from hil_bench.trace.readers import read_trace
from hil_bench.trace.replay import replay_into_controller
from tests.drives.helpers import MOTEUS_TOML, NODES, ODRIVE_TOML, moteus_scenario, odrive_scenario

PROFILES = {"odrive": (ODRIVE_TOML, odrive_scenario), "moteus": (MOTEUS_TOML, moteus_scenario)}


@pytest.fixture(autouse=True)
def _quiet(caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.CRITICAL, logger="firmware_py")


@pytest.fixture(scope="module", params=sorted(PROFILES))
def recorded(request, tmp_path_factory):
    """(kind, scenario file, trace file) of a short lock-step run that reaches running."""
    kind = request.param
    text, make = PROFILES[kind]
    out = tmp_path_factory.mktemp(kind)
    scenario_file = out / f"{kind}.toml"
    scenario_file.write_text(text)
    trace_file = out / "trace.log"
    with open_recorder(trace_file) as recorder:
        res = run_hil(make(), duration_s=0.4, listener=recorder)
    assert res.final_state == "running", res.fault_reason
    return kind, scenario_file, trace_file


def test_odrive_names_its_command_frames() -> None:
    drives = odrive_scenario().controller.drives
    frames = family_class("odrive").command_frames(drives)
    torque = [f for f in frames if f.name.endswith("Set_Input_Torque")]
    assert [f.arbitration_id for f in torque] == [od.odrive_frame_id(n, od.Cmd.SET_INPUT_TORQUE)
                                                  for n in NODES]
    assert frames[:2] == tuple(torque)          # the frame of every period first
    assert not any(f.extended for f in frames)
    assert {f.arbitration_id & 0x1F for f in frames} == set(od.HOST_COMMANDS)
    assert family_class("sphere").command_frames(drives) == ()


def test_replay_compares_both_drives_bit_exact_and_sees_a_change(recorded) -> None:
    kind, _, trace_file = recorded
    trace = read_trace(trace_file)
    make = PROFILES[kind][1]
    core = ControllerCore(make().controller)
    result = replay_into_controller(trace, core, compare=(), raw_compare=drive_frames(core))
    assert result.bit_exact, result.first
    per_drive = {name: s["compared"] for name, s in result.per_message.items() if s["compared"]}
    torque = [n for n in per_drive if "Torque" in n or kind == "moteus"]
    assert len(torque) == 2 and all(per_drive[n] > 150 for n in torque), per_drive
    changed = ControllerCore(make({"law": {"gains": {"kw": 4.4}}}).controller)
    other = replay_into_controller(trace, changed, compare=(), raw_compare=drive_frames(changed))
    assert other.mismatched > 0 and not other.bit_exact


def test_cli_replay_says_bit_exact(recorded, capsys: pytest.CaptureFixture[str]) -> None:
    kind, scenario_file, trace_file = recorded
    assert cli_main.main(["replay", str(trace_file), "--config", str(scenario_file)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("replay (lockstep): BIT-EXACT"), out
    prefix = "odrive_" if kind == "odrive" else "moteus_"
    assert sum(line.strip().startswith(prefix) for line in out.splitlines()) >= 2, out


def test_a_trace_of_other_drives_is_nothing_to_compare(recorded, tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    """The ODrive trace into a native controller: no compared frame in it is an error,
    not a DIVERGED verdict with 0 compared."""
    kind, _, trace_file = recorded
    native = Path(__file__).resolve().parents[2] / "hil_bench" / "scenarios" / "hil_demo.toml"
    assert cli_main.main(["replay", str(trace_file), "--config", str(native)]) == 2
    err = capsys.readouterr().err
    assert "nothing to compare" in err and "TorqueCmd_M0" in err and str(trace_file) in err
