"""The moteus profile's controller and emulator as the two command-line processes on one
virtual bus (kernel filters on, 29-bit and FD frames recorded): the commands to the
servos equal the in-process run's; the emulator's --moteus-fault option."""

from __future__ import annotations

from pathlib import Path

import can
import pytest

from firmware_py.config.typed import ConfigError
from hil_bench.hil.run import run_hil
from hil_bench.scenario import load_scenario
from tests.cli_pair import run_cli_pair

SCENARIO = Path(__file__).resolve().parents[2] / "hil_bench" / "scenarios" / "hil_demo_moteus.toml"


def servo_commands(frames) -> list[tuple[int, bool, bytes]]:
    """(id, FD, payload) of every host -> servo frame, in bus order."""
    return [(m.arbitration_id, bool(m.is_fd), bytes(m.data)) for m in frames
            if m.is_extended_id and m.arbitration_id & 0x8000
            and m.arbitration_id & 0x7F in (1, 3)]


def test_moteus_processes_match_the_in_process_run(tmp_path: Path) -> None:
    channel = "cli-moteus"
    ctrl_log, emu_log = run_cli_pair(SCENARIO, channel, tmp_path)
    recorded = servo_commands(can.LogReader(str(emu_log)))
    reference = servo_commands(run_hil(load_scenario(SCENARIO), duration_s=0.4,
                                       keep_frames=True).frames)
    assert len(recorded) >= 400 and all(fd for _, fd, _ in recorded)
    assert recorded[:len(reference)] == reference[:len(recorded)]
    assert servo_commands(can.LogReader(str(ctrl_log)))[:len(recorded)] == recorded


def test_emulate_moteus_fault_option() -> None:
    from hil_bench.emulator.factory import with_drive_faults
    from hil_bench.emulator.moteus.config import parse_moteus_fault
    sc = with_drive_faults(load_scenario(SCENARIO), "moteus",
                           [parse_moteus_fault("under_voltage:3:1.5")])
    assert sc.moteus_emulator.faults[-1].node == 3
    assert sc.moteus_emulator.faults[-1].start_s == 1.5
    with pytest.raises(ConfigError, match="KIND"):
        parse_moteus_fault("brownout:3")
    with pytest.raises(ConfigError, match="not odrive"):
        with_drive_faults(sc, "odrive", [])
