"""The CubeMars profile's controller and emulator as two processes on a real SocketCAN
interface (vcan2, last in the kernel-cases batch's guest): the frames to the drives
bit-identical to the in-process run."""

from __future__ import annotations

from pathlib import Path

import can
import pytest

from tests.drives.test_cubemars_cli import drive_commands

pytestmark = pytest.mark.vm


@pytest.fixture
def cubemars_lockstep(vm_case, vm_batch) -> dict:
    data = vm_case("lockstep_cubemars")
    ref = vm_batch["reference_cubemars"]
    assert ref["rc"] == 0, ref["output"][-3000:]
    return {"vcan": Path(data["log"]), "virtual": ref["trace"], "data": data}


def test_cubemars_processes_ran_to_the_end(cubemars_lockstep) -> None:
    data = cubemars_lockstep["data"]
    assert data["emulator_rc"] == 0, data["emulator_output"]
    assert data["controller_rc"] == 0, data["controller_output"]
    assert "controller RUNNING" in data["emulator_output"], data["emulator_output"]


def test_cubemars_frames_over_vcan_equal_the_virtual_bus(cubemars_lockstep) -> None:
    vcan = drive_commands(can.LogReader(str(cubemars_lockstep["vcan"])))
    virtual = drive_commands(can.LogReader(str(cubemars_lockstep["virtual"])))
    assert len(vcan) >= 2 * 200
    assert any(d[6:] != b"\x08\x00" for _, d in vcan)     # torque other than the zero count
    # the controller's shutdown frames after the emulator stopped are not in the reference
    assert vcan[:len(virtual)] == virtual
