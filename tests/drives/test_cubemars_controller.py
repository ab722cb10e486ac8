"""The controller's CubeMars family on its own, fed frames by hand through a stand-in host:
the frames it sends (torque with Kp = Kd = 0, enter / exit motor mode), wrap counting,
the error codes as faults by name, a missing reply, arming checks, configuration errors."""

from __future__ import annotations

import math

import pytest

import can_protocol as cp
import can_protocol.cubemars as cm
from firmware_py.config.drives import JointDrive
from firmware_py.config.typed import ConfigError
from firmware_py.drives import family_class
from firmware_py.drives.cubemars.config import CubeMarsDrivesConfig
from firmware_py.drives.cubemars.family import CubeMarsDrives
from firmware_py.runtime.intake import receive_filters
from tests.drives.cubemars_helpers import AK80_9, NODES, T, cubemars_scenario

DRIVES = CubeMarsDrivesConfig(host_id=0, joints=(
    JointDrive(node=10, gear_ratio=1.0, direction=1, zero_offset_turns=1.98,
               torque_limit_nm=2.5),
    JointDrive(node=11, gear_ratio=2.0, direction=-1, zero_offset_turns=0.0,
               torque_limit_nm=2.5)))


class Host:
    """The core's side of the drive interface, recorded."""

    def __init__(self) -> None:
        self.state = "ready"
        self.samples: list[tuple[int, float, float, float]] = []
        self.faults: list[str] = []

    def joint_sample(self, j: int, q: float, dq: float, now: float) -> None:
        self.samples.append((j, q, dq, now))

    def drive_fault(self, reason: str, node: int) -> None:
        self.faults.append(reason)
        self.state = "fault"


def _family(drives: CubeMarsDrivesConfig = DRIVES) -> tuple[CubeMarsDrives, Host]:
    host = Host()
    config = cubemars_scenario().controller
    return CubeMarsDrives(drives, config, host), host


def _reply(node: int, pos: float, vel: float = 0.0, torque: float = 0.0,
           error: int = 0):
    return cm.message(0, cm.pack_reply(node, pos, vel, torque, 35, error, AK80_9))


def test_registered_and_its_ids() -> None:
    assert family_class("cubemars") is CubeMarsDrives
    frames = CubeMarsDrives.command_frames(DRIVES)
    assert [(f.name, f.arbitration_id, f.extended) for f in frames] == [
        ("cubemars_10", 10, False), ("cubemars_11", 11, False)]
    assert CubeMarsDrives.receive_ids(DRIVES, cp.BusConfig()) == [0]
    ids = {f["can_id"] for f in receive_filters(cp.BusConfig(), DRIVES)}
    assert 0 in ids and not ids & set(NODES)


def test_torque_frames_carry_the_torque_with_zero_gains() -> None:
    fam, _ = _family()
    frames = fam.torque_frames([1.0, 1.0], True, 0.0)
    assert [m.arbitration_id for m in frames] == list(NODES)
    c0, c1 = (cm.unpack_command(bytes(m.data), AK80_9) for m in frames)
    assert c0.kp == c0.kd == c1.kp == c1.kd == 0.0
    # within half a count (36 / 4095 / 2 N m) of direction * tau / gear_ratio
    assert c0.torque == pytest.approx(1.0, abs=18 / 4095)
    assert c1.torque == pytest.approx(-0.5, abs=18 / 4095)
    # clamped to the joint's limit; NaN and not running are zero
    big = fam.torque_frames([100.0, float("nan")], True, 0.0)
    assert cm.unpack_command(bytes(big[0].data), AK80_9).torque == pytest.approx(2.5, abs=0.005)
    zero = cm.TorqueCommand(AK80_9).data(0.0)
    assert bytes(big[1].data) == zero
    assert all(bytes(m.data) == zero for m in fam.torque_frames([1.0, -1.0], False, 0.0))


def test_arm_enters_and_disarm_exits_motor_mode() -> None:
    fam, host = _family()
    frames = fam.command(cp.ArmCommand.ARM, 0.0)
    assert [(m.arbitration_id, bytes(m.data)) for m in frames] == [
        (10, cm.ENTER_MOTOR_MODE), (11, cm.ENTER_MOTOR_MODE)]
    zero = cm.TorqueCommand(AK80_9).data(0.0)
    out = [(m.arbitration_id, bytes(m.data)) for m in fam.command(cp.ArmCommand.DISARM, T)]
    assert out == [(10, zero), (10, cm.EXIT_MOTOR_MODE), (11, zero), (11, cm.EXIT_MOTOR_MODE)]
    assert fam.command(cp.ArmCommand.RELEASE_ESTOP, T) == []
    assert [bytes(m.data) for m in fam.estop_frames(T)][1::2] == [cm.EXIT_MOTOR_MODE] * 2


def test_replies_are_joint_samples_and_wraps_are_counted() -> None:
    fam, host = _family()
    zero0 = 2 * math.pi * 1.98                     # 12.44 rad: 0.06 rad below the wrap
    # joint 1 moves 0.05 rad per reply from 0 to 0.5 rad: its replies pass +12.5 rad
    for k in range(11):
        q = 0.05 * k
        fam.handle_raw(_reply(10, cm.wrap_position(zero0 + q, 12.5), vel=0.3), k * T)
    qs = [q for j, q, _, _ in host.samples if j == 0]
    assert qs == pytest.approx([0.05 * k for k in range(11)], abs=25 / 65535)
    assert fam.units[0].unwrap.wraps == 1
    # and back below it
    for k in range(10, -1, -1):
        fam.handle_raw(_reply(10, cm.wrap_position(zero0 + 0.05 * k, 12.5)), 1.0)
    assert fam.units[0].unwrap.wraps == 0
    assert host.samples[-1][1] == pytest.approx(0.0, abs=25 / 65535)
    # direction -1 and a reduction of 2 after the actuator
    fam.handle_raw(_reply(11, 1.0, vel=-4.0), 2.0)
    j, q, dq, now = host.samples[-1]
    assert (j, now) == (1, 2.0)
    assert q == pytest.approx(-0.5, abs=25 / 65535)
    assert dq == pytest.approx(2.0, abs=100 / 4095)
    assert host.faults == []


def test_other_motor_ids_and_short_frames_are_not_ours() -> None:
    fam, host = _family()
    fam.handle_raw(_reply(12, 1.0), 0.0)
    for n in (0, 4, 7):
        fam.handle_raw(cm.message(0, bytes([10]) + bytes(n - 1) if n else b""), 0.0)
    assert host.samples == []
    fam.handle_raw(cm.message(0, cm.pack_reply(10, 0.0, 0.0, 0.0, 35, 0, AK80_9)[:6]), 0.0)
    assert len(host.samples) == 1                # the 6-byte form: no temperature, no error


@pytest.mark.parametrize("code", sorted(cm.ERROR_NAMES))
def test_error_codes_are_faults_by_name_once_engaged(code: int) -> None:
    fam, host = _family()
    fam.handle_raw(_reply(11, 0.0, error=code), 0.0)     # not engaged: no fault yet
    assert host.faults == []
    assert not fam.may_arm(0.0)                           # but no arm with an error shown
    fam.handle_raw(_reply(11, 0.0), T)
    fam.handle_raw(_reply(10, 0.0), T)
    assert fam.may_arm(T)
    fam.command(cp.ArmCommand.ARM, T)
    host.state = "armed"
    fam.handle_raw(_reply(11, 0.0, error=code), 2 * T)
    assert host.faults == [f"drive_fault:11:{cm.ERROR_NAMES[code]}"]
    frames = fam.supervise(2 * T, "armed", host.state)
    assert [bytes(m.data) for m in frames][1::2] == [cm.EXIT_MOTOR_MODE] * 2


def test_missing_reply_is_a_fault_after_the_timeout_periods() -> None:
    fam, host = _family()
    for n in NODES:
        fam.handle_raw(_reply(n, 0.0), 0.0)
    fam.command(cp.ArmCommand.ARM, 0.0)
    host.state = "armed"
    fam.check_streams(3 * T, "armed")
    assert host.faults == []
    fam.check_streams(3 * T + 1e-6, "armed")
    assert host.faults == ["drive_stale:10:reply"]


def test_arm_needs_an_answer_from_each_drive() -> None:
    fam, host = _family()
    for n in NODES:
        fam.handle_raw(_reply(n, 0.0), 0.0)
    fam.command(cp.ArmCommand.ARM, 0.0)
    host.state = "armed"
    fam.handle_raw(_reply(10, 0.0), T)
    assert DRIVES.arm_timeout_s == 0.2
    fam.supervise(0.2, "armed", "armed")
    assert host.faults == []
    fam.supervise(0.2 + T, "armed", "armed")
    assert host.faults == ["drive_state:11:NO_REPLY"]


@pytest.mark.parametrize(("changes", "match"), [
    ({"actuator": "AK99-1"}, "drives.actuator"),
    ({"host_id": 10}, "drives.host_id"),
    ({"host_id": 1}, "ESTOP of node 1"),
])
def test_configuration_errors(changes, match) -> None:
    with pytest.raises(ConfigError, match=match):
        cubemars_scenario({"drives": changes})
