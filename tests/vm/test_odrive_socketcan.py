"""The ODrive profile's controller and emulator as two processes on a real SocketCAN
interface (vcan2 in the guest): the drive commands bit-identical to the in-process run."""

from __future__ import annotations

from pathlib import Path

import can
import pytest

from tests.drives.test_odrive_cli import drive_commands

# In the one guest batch, the first pair after the kernel and runtime cases: 226 s on a
# quiet 2-core host under TCG (controller bound at 97 s, emulator done at 221 s) in a batch
# of its own before the fork server; 68 s after it.
pytestmark = pytest.mark.vm


@pytest.fixture
def odrive_lockstep(vm_case, vm_batch) -> dict:
    data = vm_case("lockstep_odrive")
    ref = vm_batch["reference_odrive"]
    assert ref["rc"] == 0, ref["output"][-3000:]
    return {"vcan": Path(data["log"]), "virtual": ref["trace"], "data": data}


def test_odrive_processes_ran_to_the_end(odrive_lockstep) -> None:
    data = odrive_lockstep["data"]
    assert data["emulator_rc"] == 0, data["emulator_output"]
    assert data["controller_rc"] == 0, data["controller_output"]
    assert "controller RUNNING" in data["emulator_output"], data["emulator_output"]


def test_odrive_drive_frames_over_vcan_equal_the_virtual_bus(odrive_lockstep) -> None:
    vcan = drive_commands(can.LogReader(str(odrive_lockstep["vcan"])))
    virtual = drive_commands(can.LogReader(str(odrive_lockstep["virtual"])))
    torques = [d for i, d in vcan if i & 0x1F == 0x0E]
    assert len(torques) >= 2 * 200
    assert any(d != bytes(4) for d in torques)
    # the controller's shutdown frames after the emulator stopped are not in the reference
    assert vcan[:len(virtual)] == virtual
