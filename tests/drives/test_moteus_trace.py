"""Every frame of a moteus closed-loop run, both directions, parsed by the PyPI ``moteus``
package: the controller's frames carry the torques it meant (joint torque through the
gearbox, clamped, zero unless running), the emulator's replies the state it held."""

from __future__ import annotations

import math
import struct

import moteus
import pytest

from firmware_py.drives.moteus.family import MoteusDrives
from hil_bench.emulator.moteus.drives import MoteusEmulatedDrives
from hil_bench.hil.run import run_hil
from tests.drives.helpers import NODES, moteus_replies, moteus_scenario

R = moteus.Register


def _f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


@pytest.fixture(scope="module")
def recorded():
    sc = moteus_scenario()
    meant: list[tuple[list[float], bool, list]] = []
    held: list[tuple[int, int, float, float, float, float]] = []
    torque_frames, reply = MoteusDrives.torque_frames, MoteusEmulatedDrives._reply
    estimates = MoteusEmulatedDrives._estimates
    last = {}

    def spy_torque(self, tau, running, now):
        frames = torque_frames(self, tau, running, now)
        meant.append((list(tau), running, frames, self._engaged))
        return frames

    def spy_estimates(self, sv):
        last[sv.joint.node] = estimates(self, sv)
        return last[sv.joint.node]

    def spy_reply(self, sv, reads):
        data = reply(self, sv, reads)
        pos, vel = last[sv.joint.node]
        held.append((sv.joint.node, sv.mode, sv.fault, pos, vel, sv.torque_motor))
        return data

    mp = pytest.MonkeyPatch()
    mp.setattr(MoteusDrives, "torque_frames", spy_torque)
    mp.setattr(MoteusEmulatedDrives, "_reply", spy_reply)
    mp.setattr(MoteusEmulatedDrives, "_estimates", spy_estimates)
    try:
        res = run_hil(sc, duration_s=0.6, keep_frames=True)
    finally:
        mp.undo()
    return sc, res, meant, held


def test_run_reaches_running(recorded):
    _, res, meant, held = recorded
    assert res.final_state == "running", res.fault_reason
    assert any(running for _, running, _, _ in meant)
    assert all(m.is_fd and m.bitrate_switch and m.dlc == len(m.data) == 32
               for _, _, frames, engaged in meant if engaged for m in frames)


def test_controller_frames_carry_the_torque_meant(recorded):
    sc, _, meant, _ = recorded
    joints = sc.drives.joints
    n_torque = 0
    for tau, running, frames, engaged in meant:
        for jd, value, msg in zip(joints, tau, frames, strict=True):
            assert msg.arbitration_id == 0x8000 | sc.drives.host_id << 8 | jd.node
            parsed = moteus.parse_registers(bytes(msg.data))
            assert parsed.query == [(R.MODE, 0), (R.POSITION, 3), (R.VELOCITY, 3),
                                    (R.TORQUE, 3), (R.FAULT, 0)]
            if not engaged:
                assert parsed.command == {}
                continue
            cmd = parsed.command
            want = jd.direction * value / jd.gear_ratio if running else 0.0
            want = min(max(want, -jd.torque_limit_nm), jd.torque_limit_nm)
            assert cmd[R.MODE] == moteus.Mode.POSITION
            assert cmd[R.COMMAND_FEEDFORWARD_TORQUE] == _f32(want)
            assert cmd[R.COMMAND_KP_SCALE] == 0.0 and cmd[R.COMMAND_KD_SCALE] == 0.0
            assert cmd[R.COMMAND_POSITION_MAX_TORQUE] == _f32(jd.torque_limit_nm)
            assert cmd[R.COMMAND_TIMEOUT] == _f32(jd.watchdog_timeout_s)
            n_torque += running
    assert n_torque > 400


def test_emulator_replies_carry_the_state_held(recorded):
    _, res, _, held = recorded
    replies = moteus_replies(res.frames)
    # the answers to the last period's queries are still queued when the run ends
    assert len(held) - 2 == len(replies) > 500
    for (_, node, values), (h_node, mode, fault, pos, vel, torque) in zip(
            replies, held[:len(replies)], strict=True):
        assert node == h_node and node in NODES
        assert values[R.MODE] == mode and values[R.FAULT] == fault
        assert values[R.POSITION] == _f32(pos) and values[R.VELOCITY] == _f32(vel)
        assert values[R.TORQUE] == _f32(torque)
        assert math.isfinite(values[R.POSITION])
