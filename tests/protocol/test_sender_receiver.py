"""Sender -> Receiver round trips for every function, determinism, configuration."""

from __future__ import annotations

import random
from pathlib import Path

import pytest

import can_protocol as cp
from firmware_py.config.typed import ConfigError, build

from .helpers import random_values

CFG = cp.BusConfig()


def _all_frames(tx: cp.Sender, rng: random.Random):
    for function, node, _ in cp.id_table(tx.config):
        cls = cp.FRAME_TYPES[function]
        yield tx.frame(cls(node, 0, *random_values(rng, function)))


@pytest.mark.parametrize("layout", ["function_major", "node_major"])
def test_round_trip_every_frame(layout):
    cfg = cp.BusConfig(layout=layout)
    tx, rx = cp.Sender(cfg, own_node=cfg.bench), cp.Receiver(cfg)
    rng = random.Random(7)
    for _ in range(40):
        for msg in _all_frames(tx, rng):
            value = rx.decode(msg)
            assert cp.frame_id(cfg, *cp.split_frame_id(cfg, msg.arbitration_id)) == \
                msg.arbitration_id
            assert value.node == cp.split_frame_id(cfg, msg.arbitration_id)[1]
            for got, sent in zip(value[2:], _reencode(value), strict=True):
                assert got == sent
    assert rx.accepted == 40 * len(cp.id_table(cfg))
    assert sum(rx.rejections.values()) == 0


_FUNCTION_OF = {cls: f for f, cls in cp.FRAME_TYPES.items()}


def _reencode(value):
    """Decoded values are fixed points of encode/decode."""
    data = cp.encode_payload(value)
    return cp.decode_payload(_FUNCTION_OF[type(value)], value.node, data)[2:]


def test_typed_helpers_and_enums():
    tx, rx = cp.Sender(CFG, own_node=CFG.controller), cp.Receiver(CFG)
    got = rx.decode(tx.torque_cmd(CFG.motors[1], -1.234, timestamp=3.5))
    assert got == cp.TorqueCmd(CFG.motors[1], 0, cp.TorqueMode.TORQUE, -1.234)
    assert isinstance(got.mode, cp.TorqueMode)
    done = rx.decode(tx.step_done(70_000, cp.StepStatus.FAULT))
    assert done.step_index == 70_000 % 65536 and done.status is cp.StepStatus.FAULT
    status = rx.decode(tx.controller_status(cp.ControllerState.FAULT, cp.FaultReason.E2E, 4,
                                            overruns=65537, frames_rejected=3))
    assert status.state is cp.ControllerState.FAULT and status.overruns == 1
    timing = rx.decode(tx.controller_timing(120.4, 300.0, 9000.0, -2.0))
    assert timing[2:] == (120, 300, 8191, 0)
    # a 42 ms pause of the loop keeps its length; the median and the jitter saturate
    timing = rx.decode(tx.controller_timing(1500.0, 300.0, 800.0, 42_000.4))
    assert timing[2:] == (1023, 300, 800, 42_000)
    assert rx.decode(tx.controller_timing(60.0, 80.0, 90.0, 1e6))[5] == 65535
    bench = cp.Sender(CFG, own_node=CFG.bench)
    step = rx.decode(bench.step(12, 24_000))
    assert step.virtual_time_s == pytest.approx(0.024) and step.node == CFG.bench
    gyro = rx.decode(bench.imu_gyro(0.5, -0.25, 15.9995, status=1))
    assert gyro.status == 1
    assert gyro[3:] == pytest.approx((0.5, -0.25, 15.9995), abs=5.5e-4)  # half an LSB


def test_counters_advance_per_stream_and_wrap():
    tx = cp.Sender(CFG, own_node=CFG.controller)
    m0, m1 = CFG.motors
    counters = [tx.torque_cmd(m0, 0.0).data[1] & 0x0F for _ in range(18)]
    assert counters == [i % 16 for i in range(18)]
    assert tx.next_counter(cp.Function.TORQUE_CMD, m1) == 0
    assert tx.next_counter(cp.Function.TORQUE_CMD, m0) == 2


def test_failed_encode_does_not_consume_a_counter():
    tx = cp.Sender(CFG, own_node=CFG.controller)
    with pytest.raises(cp.EncodeError):
        tx.torque_cmd(CFG.motors[0], float("nan"))
    assert tx.next_counter(cp.Function.TORQUE_CMD, CFG.motors[0]) == 0
    with pytest.raises(cp.EncodeError):
        tx.torque_cmd(CFG.imu, 0.0)  # not a motor: not in the contract


def test_deterministic_bit_identical_frames():
    def run():
        tx = cp.Sender(CFG, own_node=CFG.bench)
        rng = random.Random(3)
        return [(m.arbitration_id, bytes(m.data)) for _ in range(5) for m in _all_frames(tx, rng)]
    assert run() == run()


def test_built_from_toml_table_with_typed_builder():
    cfg = build(cp.BusConfig, {"controller": 17, "motors": [18, 19], "imu": 20, "bench": 21},
                "bus")
    assert cfg.motors == (18, 19)
    assert cp.frame_id(cfg, cp.Function.TORQUE_CMD, 18) == 1 << 6 | 18
    with pytest.raises(ConfigError, match=r"bus\.motors\[1\]"):
        build(cp.BusConfig, {"motors": [2, 64]}, "bus")
    with pytest.raises(ConfigError, match=r"bus\.imu.*low 4 bits"):
        build(cp.BusConfig, {"imu": 0x12}, "bus")       # 0x12 & 0xF == motors[0] & 0xF
    with pytest.raises(ConfigError, match=r"bus\.nodes: unknown key"):
        build(cp.BusConfig, {"nodes": 1}, "bus")


def test_fd_variant_round_trip_and_classic_receiver_refuses_fd():
    fd_cfg = cp.BusConfig(fd=True)
    tx = cp.Sender(fd_cfg, own_node=fd_cfg.bench)
    msg = tx.encoder(fd_cfg.motors[0], 0.25, 1.0)
    assert msg.is_fd and msg.bitrate_switch
    assert cp.Receiver(fd_cfg).decode(msg).angle_rad == 0.25
    with pytest.raises(cp.FrameRejected) as info:
        cp.Receiver(CFG).decode(msg)
    assert info.value.reason is cp.RejectReason.FRAME_FORMAT
    assert cp.busload(1000.0, config=fd_cfg)["format"] == "can_fd_brs"


def test_bus_table_of_a_scenario_reaches_both_composites(tmp_path):
    from pathlib import Path

    from firmware_py.control.registry import load_controller_config
    from hil_bench.scenario import load_scenario

    folder = Path(__file__).parents[2] / "hil_bench" / "scenarios"
    scenarios = [p for p in sorted(folder.glob("*.toml")) if "[bus]" not in p.read_text()]
    if not scenarios:
        pytest.skip("no scenario files yet")
    path = tmp_path / "with_bus.toml"
    path.write_text(scenarios[0].read_text() + '\n[bus]\nmotors = [8, 9]\nlayout = "node_major"\n')
    expected = cp.BusConfig(motors=(8, 9), layout="node_major")
    assert load_controller_config(path).bus == expected
    assert load_scenario(path).bus == expected == load_scenario(path).controller.bus
    path.write_text(scenarios[0].read_text() + "\n[bus]\nmotors = [8, 99]\n")
    with pytest.raises(ConfigError, match=r"bus\.motors\[1\]"):
        load_controller_config(path)


def _message_fields(m) -> tuple:
    return (m.timestamp, m.arbitration_id, m.is_extended_id, m.is_remote_frame,
            m.is_error_frame, m.channel, m.dlc, m.data, type(m.data), m.is_fd, m.is_rx,
            m.bitrate_switch, m.error_state_indicator)


@pytest.mark.parametrize("fd", [False, True])
def test_built_messages_are_those_of_the_message_constructor(fd):
    """The generated builders store the fields a ``can.Message(...)`` of the encoded
    payload has, and advance the stream's counter as ``encode`` numbers it."""
    import can

    cfg = cp.BusConfig(fd=fd)
    rng = random.Random(11)
    for own in (cfg.bench, cfg.controller):
        tx = cp.Sender(cfg, own_node=own)
        for _ in range(20):
            for function, node, fid in cp.id_table(cfg):
                values = random_values(rng, function)
                counter = tx.next_counter(function, node)
                msg = tx.frame(cp.FRAME_TYPES[function](node, 0, *values), timestamp=0.125)
                data = cp.encode_payload(cp.FRAME_TYPES[function](node, counter, *values))
                ref = can.Message(timestamp=0.125, arbitration_id=fid, is_extended_id=False,
                                  data=data, is_fd=fd, bitrate_switch=fd)
                assert _message_fields(msg) == _message_fields(ref)
        # the typed helpers go through the same builders (their own fast paths)
        built = [tx.torque_cmd(cfg.motors[0], 0.5, timestamp=2.0),
                 tx.encoder(cfg.motors[1], 0.25, -1.0, timestamp=2.0),
                 tx.imu_gyro(0.1, 0.2, 0.3, status=1, timestamp=2.0),
                 tx.imu_accel(1.0, 2.0, 9.81, timestamp=2.0),
                 tx.motor_status(cfg.motors[0], cp.MotorState.ARMED, cp.MotorFault.NONE,
                                 1.5, 2.0, 24.0, timestamp=2.0)]
        if own == cfg.bench:
            built.append(tx.step(70000, 123456, timestamp=2.0))
        else:
            built += [tx.step_done(70000, timestamp=2.0),
                      tx.controller_status(cp.ControllerState.RUNNING, cp.FaultReason.NONE,
                                           overruns=70000, timestamp=2.0, degraded=True)]
        rx = cp.Receiver(cfg)
        for msg in built:
            value = rx.decode(msg)
            ref = can.Message(timestamp=2.0, arbitration_id=msg.arbitration_id,
                              is_extended_id=False, data=cp.encode_payload(value),
                              is_fd=fd, bitrate_switch=fd)
            assert _message_fields(msg) == _message_fields(ref)


def test_a_node_outside_the_contract_is_refused_by_every_typed_helper():
    tx = cp.Sender(CFG, own_node=0x3E)       # a node without step / status streams
    for call in (lambda: tx.torque_cmd(CFG.imu, 0.0), lambda: tx.encoder(CFG.imu, 0.0, 0.0),
                 lambda: tx.motor_status(CFG.imu, cp.MotorState.ARMED, cp.MotorFault.NONE,
                                         0.0, 0.0, 24.0),
                 lambda: tx.step(0, 0), lambda: tx.step_done(0),
                 lambda: tx.controller_status(cp.ControllerState.READY, cp.FaultReason.NONE)):
        with pytest.raises(cp.EncodeError, match="not in the contract"):
            call()
    assert set(tx._counters.values()) == {0}


def test_the_timing_frames_saturation_is_the_dbcs_range() -> None:
    """The sender's per-field saturation is each ControllerTiming signal's range in
    sphere.dbc (as cantools reads it), so a value is never wrapped by the packing."""
    import cantools

    from can_protocol.sender import _TIMING_MAX

    msg = cantools.database.load_file(str(Path(cp.__file__).with_name("sphere.dbc"))
                                      ).get_message_by_name("ControllerTiming")
    names = ("ComputeP50", "ComputeP99", "ComputeMax", "JitterMax")
    assert _TIMING_MAX == tuple(int(msg.get_signal_by_name(n).maximum) for n in names)
    assert _TIMING_MAX == tuple(2 ** msg.get_signal_by_name(n).length - 1 for n in names)
