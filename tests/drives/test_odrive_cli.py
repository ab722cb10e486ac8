"""The ODrive profile through the console scripts (``firmware-py run`` and ``hil-bench
emulate`` on python-can's virtual bus, with their kernel filters): the same drive frames,
bit for bit, as the in-process run."""

from __future__ import annotations

from pathlib import Path

import can

import can_protocol.odrive as od
from hil_bench.cli import main as bench_cli
from hil_bench.hil.run import run_hil
from hil_bench.scenario import load_scenario
from tests.cli_pair import run_cli_pair

SCENARIO = Path(__file__).resolve().parents[2] / "hil_bench" / "scenarios" / "hil_demo_odrive.toml"


def drive_commands(frames) -> list[tuple[int, bytes]]:
    """(id, payload) of every host -> ODrive command and request, in bus order."""
    host_cmds = {od.Cmd.SET_INPUT_TORQUE, od.Cmd.SET_AXIS_STATE, od.Cmd.SET_CONTROLLER_MODE,
                 od.Cmd.CLEAR_ERRORS, od.Cmd.ESTOP, od.Cmd.GET_VERSION}
    out = []
    for m in frames:
        node, cmd = od.split_id(m.arbitration_id)
        if node in (1, 3) and cmd in host_cmds and (m.is_remote_frame or cmd != 0):
            out.append((m.arbitration_id, bytes(m.data)))
    return out


def test_odrive_processes_match_the_in_process_run(tmp_path: Path) -> None:
    channel = "cli-odrive"
    ctrl_log, emu_log = run_cli_pair(SCENARIO, channel, tmp_path)
    recorded = drive_commands(can.LogReader(str(emu_log)))
    reference = drive_commands(run_hil(load_scenario(SCENARIO), duration_s=0.4,
                                       keep_frames=True).frames)
    torques = [d for i, d in recorded if i & 0x1F == od.Cmd.SET_INPUT_TORQUE]
    assert len(torques) >= 400
    assert any(d != bytes(4) for d in torques)
    assert recorded[:len(reference)] == reference[:len(recorded)]
    assert drive_commands(can.LogReader(str(ctrl_log)))[:len(recorded)] == recorded


def test_emulate_odrive_fault_option() -> None:
    import pytest

    from firmware_py.config.typed import ConfigError
    from hil_bench.emulator.factory import with_drive_faults
    from hil_bench.emulator.odrive.config import parse_odrive_fault
    sc = with_drive_faults(load_scenario(SCENARIO), "odrive",
                           [parse_odrive_fault("drv_fault:3:1.5")])
    assert sc.odrive_emulator.faults[-1].node == 3
    assert sc.odrive_emulator.faults[-1].start_s == 1.5
    with pytest.raises(ConfigError, match="KIND:NODE"):
        parse_odrive_fault("melt:1")
    code = bench_cli.main(["emulate", "--config", str(SCENARIO), "--interface", "virtual",
                           "--channel", "x", "--odrive-fault", "nonsense"])
    assert code == 2
