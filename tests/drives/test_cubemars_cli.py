"""The CubeMars profile's controller and emulator as the two command-line processes on
one virtual bus (kernel filters on): the frames to the drives equal the in-process run's;
the emulator's --cubemars-fault option."""

from __future__ import annotations

from pathlib import Path

import can
import pytest

from firmware_py.config.typed import ConfigError
from hil_bench.hil.run import run_hil
from hil_bench.scenario import load_scenario
from tests.cli_pair import run_cli_pair
from tests.drives.cubemars_helpers import to_drives

SCENARIO = (Path(__file__).resolve().parents[2] / "hil_bench" / "scenarios"
            / "hil_demo_cubemars.toml")


def drive_commands(frames) -> list[tuple[int, bytes]]:
    """(motor id, payload) of every frame to a drive, in bus order."""
    return [(n, d) for _, n, d in to_drives(list(frames))]


def test_cubemars_processes_match_the_in_process_run(tmp_path: Path) -> None:
    ctrl_log, emu_log = run_cli_pair(SCENARIO, "cli-cubemars", tmp_path)
    recorded = drive_commands(can.LogReader(str(emu_log)))
    reference = drive_commands(run_hil(load_scenario(SCENARIO), duration_s=0.4,
                                       keep_frames=True).frames)
    assert len(recorded) >= 400
    assert recorded[:len(reference)] == reference[:len(recorded)]
    assert drive_commands(can.LogReader(str(ctrl_log)))[:len(recorded)] == recorded


def test_emulate_cubemars_fault_option() -> None:
    from hil_bench.emulator.cubemars.config import CubeMarsFault
    from hil_bench.emulator.factory import with_drive_faults
    sc = with_drive_faults(load_scenario(SCENARIO), "cubemars",
                           [CubeMarsFault.parse("encoder_fault:11:1.5:0.2", "--cubemars-fault")])
    f = sc.cubemars_emulator.faults[-1]
    assert (f.kind, f.node, f.start_s, f.duration_s) == ("encoder_fault", 11, 1.5, 0.2)
    with pytest.raises(ConfigError, match="KIND"):
        CubeMarsFault.parse("brownout:11", "--cubemars-fault")
    with pytest.raises(ConfigError, match="not moteus"):
        with_drive_faults(sc, "moteus", [])
