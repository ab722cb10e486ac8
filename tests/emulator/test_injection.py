"""Fault injection on single frames, and the emulator core's own behaviour."""

from __future__ import annotations

import numpy as np
import pytest

import can_protocol as cp
from firmware_py.model.kinematics import contact_to_quat
from hil_bench.emulator.config import FaultEvent, FaultsConfig
from hil_bench.emulator.core import EmulatorCore
from hil_bench.emulator.faults import FaultInjector
from hil_bench.emulator.initial import chart_to_matrix, initial_plant_state, matrix_to_quat
from hil_bench.hil.setup import initial_state, scenario_with
from hil_bench.scenario import load_scenario, scenario_path

BUS = cp.BusConfig()


def _gyro_frames(n: int) -> list:
    tx = cp.Sender(BUS, own_node=BUS.bench)
    return [tx.imu_gyro(0.1, -0.2, 0.3) for _ in range(n)]


def _inject(kind: str, **kw):
    inj = FaultInjector(FaultsConfig(events=(FaultEvent(kind=kind, target="imu", start_s=1.0,
                                                         **kw),), seed=1), BUS)
    frames = _gyro_frames(6)
    out = [inj.process("imu", m, 0.5 + 0.2 * i) for i, m in enumerate(frames)]
    return frames, out, inj


def test_faults_start_on_time_and_hit_only_their_stream() -> None:
    frames, out, inj = _inject("drop_stream")
    assert out[:3] == frames[:3] and out[3:] == [None] * 3     # t = 1.1, 1.3, 1.5 dropped
    assert inj.process("encoder", frames[0], 2.0) is frames[0]


@pytest.mark.parametrize("kind,reason", [
    ("corrupt_crc", cp.RejectReason.CRC),
    ("nan_value", cp.RejectReason.OUT_OF_RANGE),
    ("out_of_range", cp.RejectReason.OUT_OF_RANGE),
])
def test_corrupted_frames_are_rejected_for_the_right_reason(kind, reason) -> None:
    _, out, _ = _inject(kind)
    rx = cp.Receiver(BUS)
    for m in out[:3]:
        rx.decode(m)
    with pytest.raises(cp.FrameRejected) as err:
        rx.decode(out[3])
    assert err.value.reason == reason


def test_frozen_counter_keeps_a_valid_crc() -> None:
    _, out, _ = _inject("freeze_counter")
    rx = cp.Receiver(BUS)
    for m in out[:4]:
        rx.decode(m)                        # the first frozen frame is still the next one
    with pytest.raises(cp.FrameRejected) as err:
        rx.decode(out[4])
    assert err.value.reason == cp.RejectReason.COUNTER_REPEAT
    frozen = cp.decode_payload(cp.Function.IMU_GYRO, BUS.imu, bytes(out[4].data))
    assert frozen.wx == pytest.approx(0.1, abs=1e-3)


def test_delayed_frames_come_out_later_in_order() -> None:
    frames, out, inj = _inject("delay_frames", delay_s=0.5)
    assert out[3:] == [None] * 3
    assert inj.due(1.5) == []
    assert inj.due(1.7) == frames[3:4]
    assert inj.due(2.1) == frames[4:6]


def test_drop_fraction_is_seeded() -> None:
    def run(seed: int) -> list[bool]:
        inj = FaultInjector(FaultsConfig(events=(FaultEvent(kind="drop_frames", fraction=0.5),),
                                         seed=seed), BUS)
        return [inj.process("imu", m, 0.0) is None for m in _gyro_frames(200)]

    assert run(3) == run(3) != run(4)
    assert 60 < sum(run(3)) < 140


@pytest.fixture(scope="module")
def scenario():
    return scenario_with({"scenario": {"duration_s": 1.0}})


def test_emulator_holds_the_robot_until_both_drives_are_armed(scenario) -> None:
    emu = EmulatorCore(scenario, y0=initial_state(scenario), noise=False)
    frames = emu.advance(0.1)
    ids = [m.arbitration_id for m in frames]
    # 500 Hz IMU and encoders over [0, 0.1]: 51 samples of each frame; 50 Hz status
    assert ids.count(0x104) == 51 and ids.count(0x0C2) == 51 and ids.count(0x242) == 6
    np.testing.assert_array_equal(emu.true_state, emu.y0)
    tx = cp.Sender(BUS, own_node=BUS.controller)
    emu.handle(tx.arm_cmd(BUS.motors[0], cp.ArmCommand.ARM), 0.1)
    assert emu.t_release is None
    emu.handle(tx.arm_cmd(BUS.motors[1], cp.ArmCommand.ARM), 0.1)
    assert emu.t_release == pytest.approx(0.1)
    for k in range(50):
        t = 0.1 + 0.002 * k
        for n in BUS.motors:
            emu.handle(tx.torque_cmd(n, 0.5), t)
        emu.advance(t + 0.002)
    assert emu.plant_time == pytest.approx(0.1)
    assert np.all(emu.applied_torque == pytest.approx(0.5))
    assert not np.allclose(emu.true_state, emu.y0)              # it moved
    emu.handle(cp.Sender(BUS, own_node=BUS.bench).estop(cp.FaultReason.OPERATOR), 0.2)
    emu.advance(0.21)
    assert all(d.state == "estop" for d in emu.drives.models) and not emu.applied_torque.any()


def test_bench_side_initial_state_matches_the_offline_simulation() -> None:
    rng = np.random.default_rng(2)
    for _ in range(20):
        x = rng.uniform([-1, -1, -3, -1.2, -3], [1, 1, 3, 1.2, 3])
        q_bench = matrix_to_quat(chart_to_matrix(*x[2:]))
        q_ctrl = contact_to_quat(x)
        assert min(np.abs(q_bench - q_ctrl).max(), np.abs(q_bench + q_ctrl).max()) < 1e-12
    s = load_scenario(scenario_path("ball_robot"))
    np.testing.assert_allclose(initial_plant_state(s), initial_state(s), atol=1e-12)
