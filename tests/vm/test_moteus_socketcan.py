"""The moteus profile's controller and emulator as two processes on a real SocketCAN
interface with the CAN FD MTU (vcan3 in the guest): the commands to the servos, FD frames
with 29-bit ids, bit-identical to the in-process run."""

from __future__ import annotations

from pathlib import Path

import can
import pytest

from tests.drives.test_moteus_cli import servo_commands

# In the one guest batch after the ODrive pair: 202 s in the guest on a quiet 2-core host
# under TCG (controller bound at 60 s, emulator done at 197 s) in a batch of its own before
# the fork server; 51 s after it.
pytestmark = pytest.mark.vm


@pytest.fixture
def moteus_lockstep(vm_case, vm_batch) -> dict:
    data = vm_case("lockstep_moteus")
    ref = vm_batch["reference_moteus"]
    assert ref["rc"] == 0, ref["output"][-3000:]
    return {"vcan": Path(data["log"]), "virtual": ref["trace"], "data": data}


def test_moteus_processes_ran_to_the_end(moteus_lockstep) -> None:
    data = moteus_lockstep["data"]
    assert data["emulator_rc"] == 0, data["emulator_output"]
    assert data["controller_rc"] == 0, data["controller_output"]
    assert "controller RUNNING" in data["emulator_output"], data["emulator_output"]


def test_moteus_frames_over_fd_vcan_equal_the_virtual_bus(moteus_lockstep) -> None:
    vcan = servo_commands(can.LogReader(str(moteus_lockstep["vcan"])))
    virtual = servo_commands(can.LogReader(str(moteus_lockstep["virtual"])))
    assert len(vcan) >= 2 * 200 and all(fd for _, fd, _ in vcan)
    # the controller's shutdown frames after the emulator stopped are not in the reference
    assert vcan[:len(virtual)] == virtual
