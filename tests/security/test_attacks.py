"""The attack suite's pure part: an attacker with the published DBC (CRC polynomial and
E2E data IDs) and a recording of the bus, against the receivers of the authenticated
contract. Every forged or replayed frame must be refused; none may raise.

The bus parts (the controller and the emulator under attack in a lock-step run) come
with the integration of authentication into the nodes.
"""

from __future__ import annotations

import random

import can_protocol as cp
from can_protocol.budget import classic_frame_bits
from can_protocol.secoc import (
    AuthStatus,
    HeldPdu,
    RxStream,
    TxStream,
    WindowReceiver,
    WindowSender,
    auth_table,
    load_key_file,
    verify_sync,
)
from can_protocol.secoc.sync import engines_of

from .conftest import make_node

CFG = cp.BusConfig()
SPEC = {s.name: s for s in auth_table().values()}
BENCH, CTRL, IMU = CFG.bench, CFG.controller, CFG.imu


def _rx(name: str) -> RxStream:
    s = SPEC[name]
    return RxStream(s.data_id, s.dlc, s.mac_bits, s.fv_bits)


def _tx(name: str) -> TxStream:
    s = SPEC[name]
    return TxStream(s.data_id, s.mac_bits, s.fv_bits)


def _nodes(key_path, tmp_path):
    """The operator's bench and the controller, synchronised."""
    bench, ctrl = make_node(BENCH, key_path, tmp_path), make_node(CTRL, key_path, tmp_path)
    arm_tx = bench.add_tx(_tx("ArmCmd_Controller"))
    arm_rx = ctrl.add_rx(BENCH, _rx("ArmCmd_Controller"))
    assert ctrl.on_sync(BENCH, bench.begin_trip()).status is AuthStatus.OK
    return bench, ctrl, arm_tx, arm_rx


def _forged_e2e(frame) -> bytes:
    """A frame the attacker builds with the DBC: valid CRC and the next alive counter."""
    data = bytes(frame.data)
    assert cp.e2e_crc(data, cp.data_id(*cp.split_frame_id(CFG, frame.arbitration_id))) == data[0]
    return data


def test_forged_release_and_arm_after_an_estop_are_refused(key_path, tmp_path) -> None:
    bench, ctrl, arm_tx, arm_rx = _nodes(key_path, tmp_path)
    attacker = cp.Sender(CFG, own_node=BENCH)
    assert not SPEC["EStop_Bench"].authenticated          # stopping is always allowed
    rng = random.Random(25)
    accepted = 0
    for command in (cp.ArmCommand.RELEASE_ESTOP, cp.ArmCommand.ARM, cp.ArmCommand.CLEAR_FAULT,
                    cp.ArmCommand.DISARM):
        plain = _forged_e2e(attacker.arm_cmd(CTRL, command))
        tries = [plain]                                               # no MAC at all
        tries += [plain + rng.randbytes(4) for _ in range(200)]       # random trailers
        tries += [plain + bytes((low,)) + rng.randbytes(3) for low in range(256)]
        for data in tries:
            status = arm_rx.verify(ctrl.engine_for(BENCH), data).status
            assert status in (AuthStatus.UNAUTHENTICATED, AuthStatus.BAD_MAC, AuthStatus.STALE)
            accepted += status is AuthStatus.OK
    assert accepted == 0
    genuine = cp.Sender(CFG, own_node=BENCH).arm_cmd(CTRL, cp.ArmCommand.RELEASE_ESTOP)
    secured = arm_tx.secure(bench.tx_engine, bytes(genuine.data))
    assert arm_rx.verify(ctrl.engine_for(BENCH), secured).status is AuthStatus.OK


def test_replayed_commands_are_stale_even_on_the_second_try(key_path, tmp_path) -> None:
    bench, ctrl, arm_tx, arm_rx = _nodes(key_path, tmp_path)
    op = cp.Sender(CFG, own_node=BENCH)
    recorded = [arm_tx.secure(bench.tx_engine, bytes(op.arm_cmd(CTRL, c).data))
                for c in (cp.ArmCommand.ARM, cp.ArmCommand.DISARM) * 10]
    for data in recorded:
        assert arm_rx.verify(ctrl.engine_for(BENCH), data).status is AuthStatus.OK
    for data in recorded * 2:                      # replayed, twice over
        assert arm_rx.verify(ctrl.engine_for(BENCH), data).status is AuthStatus.STALE


def test_forged_setpoints_and_position_fixes_are_never_released(key_path, tmp_path) -> None:
    bench, ctrl, _, _ = _nodes(key_path, tmp_path)
    attacker = cp.Sender(CFG, own_node=BENCH)
    held = HeldPdu(ctrl.add_rx(BENCH, _rx("Setpoint")), cp.Function.SETPOINT)
    rng = random.Random(1)
    for _ in range(40):                            # 40 forged 0.5 m/s setpoints
        held.hold(_forged_e2e(attacker.setpoint(CTRL, 0.5, 0.0)))
        crypto = bytes((cp.Function.SETPOINT,)) + rng.randbytes(4)
        assert held.release(ctrl.engine_for(BENCH), crypto).status is not AuthStatus.OK
    fixes = HeldPdu(ctrl.add_rx(CFG.localizer, _rx("PositionFix")), cp.Function.POSITION_FIX)
    fix = cp.Sender(CFG, own_node=CFG.localizer).position_fix(5.0, -3.0, 0.001, 0.0)
    assert fixes.hold(_forged_e2e(fix)) is AuthStatus.PENDING
    assert fixes.release(ctrl.engine_for(CFG.localizer), bytes((12, 0, 0, 0, 0))).status is \
        AuthStatus.UNAUTHENTICATED                  # the localizer never synchronised


def _imu_window(key_path, tmp_path):
    imu, ctrl = make_node(IMU, key_path, tmp_path), make_node(CTRL, key_path, tmp_path)
    streams = tuple(SPEC[n].data_id for n in ("ImuGyro", "ImuAccel", "ImuMag"))
    tx = imu.add_tx(WindowSender(0x3C4, streams))
    rx = ctrl.add_rx(IMU, WindowReceiver(0x3C4, streams, max_frames=20))
    ctrl.on_sync(IMU, imu.begin_trip())
    return imu, ctrl, tx, rx


def test_forged_gyro_frames_fail_their_window(key_path, tmp_path) -> None:
    """A forged 30 rad/s gyro frame with the next alive counter (what made the genuine
    frames count as counter repeats), on classic CAN: caught at the authenticator."""
    imu, ctrl, tx, rx = _imu_window(key_path, tmp_path)
    genuine, attacker = cp.Sender(CFG, own_node=IMU), cp.Sender(CFG, own_node=IMU)
    gyro_id = SPEC["ImuGyro"].data_id
    results = []
    for window in range(10):
        for k in range(6):
            data = bytes(genuine.imu_gyro(0.01, 0.0, 0.0).data)
            tx.cover(gyro_id, data)
            rx.observe(gyro_id, data)
            if window % 2 and k == 3:
                forged = _forged_e2e(attacker.imu_gyro(30.0, 0.0, 0.0))
                assert rx.observe(gyro_id, forged) is AuthStatus.PENDING
        results.append(rx.check(ctrl.engine_for(IMU), tx.authenticator(imu.tx_engine)).status)
    assert results == [AuthStatus.OK, AuthStatus.BAD_MAC] * 5


def test_replayed_step_frames_fail_their_window(key_path, tmp_path) -> None:
    bench, ctrl = make_node(BENCH, key_path, tmp_path), make_node(CTRL, key_path, tmp_path)
    step_id = SPEC["Step"].data_id
    tx = bench.add_tx(WindowSender(0x3C5, (step_id,)))
    rx = ctrl.add_rx(BENCH, WindowReceiver(0x3C5, (step_id,), max_frames=8))
    ctrl.on_sync(BENCH, bench.begin_trip())
    s = cp.Sender(CFG, own_node=BENCH)
    steps = [bytes(s.step(k, 2000 * k).data) for k in range(12)]
    for data in steps[:6]:
        tx.cover(step_id, data)
        rx.observe(step_id, data)
    assert rx.check(ctrl.engine_for(BENCH), tx.authenticator(bench.tx_engine)).status \
        is AuthStatus.OK
    for data in steps[6:]:
        tx.cover(step_id, data)
        rx.observe(step_id, data)
    rx.observe(step_id, steps[2])                  # one replayed step
    assert rx.check(ctrl.engine_for(BENCH), tx.authenticator(bench.tx_engine)).status \
        is AuthStatus.BAD_MAC


def test_recording_replayed_after_a_restart_is_refused(key_path, tmp_path) -> None:
    bench, ctrl, arm_tx, arm_rx = _nodes(key_path, tmp_path)
    sync_yesterday = bench.begin_trip()
    ctrl.on_sync(BENCH, sync_yesterday)
    op = cp.Sender(CFG, own_node=BENCH)
    recording = [arm_tx.secure(bench.tx_engine, bytes(op.arm_cmd(CTRL, cp.ArmCommand.ARM).data))
                 for _ in range(50)]
    today = make_node(CTRL, key_path, tmp_path, create=False)
    rx = today.add_rx(BENCH, _rx("ArmCmd_Controller"))
    seen = [today.on_sync(BENCH, sync_yesterday).status]
    seen += [rx.verify(today.engine_for(BENCH), d).status for d in recording]
    bench_today = make_node(BENCH, key_path, tmp_path, create=False)
    today.on_sync(BENCH, bench_today.begin_trip())
    seen += [rx.verify(today.engine_for(BENCH), d).status for d in recording]
    assert AuthStatus.OK not in seen and seen[0] is AuthStatus.STALE


def test_resync_abuse_is_refused(key_path, tmp_path, engine) -> None:
    """An unauthenticated sync, a replayed sync and a replayed request move nothing."""
    bench, ctrl, arm_tx, arm_rx = _nodes(key_path, tmp_path)
    rng = random.Random(9)
    before = dict(ctrl.state.accepted)
    for _ in range(2000):
        head = bytes((1 | rng.choice((0, 0x10)),)) + rng.randrange(1, 1 << 24).to_bytes(3, "little")
        assert ctrl.on_sync(BENCH, head + rng.randbytes(4)).status is AuthStatus.BAD_MAC
    assert ctrl.state.accepted == before
    request = ctrl.begin_trip(request=True)
    assert bench.on_sync(CTRL, request).request
    assert bench.on_sync(CTRL, request).status is AuthStatus.STALE   # no second new trip
    frame = arm_tx.secure(bench.tx_engine, bytes((0, 1)))
    assert arm_rx.verify(ctrl.engine_for(BENCH), frame).status is AuthStatus.OK


def test_mac_guessing_at_the_full_bus_rate_for_10_s(key_path, tmp_path, capsys) -> None:
    """The cheapest secured frame (ArmCmd, 6 bytes) back to back without stuff bits for
    10 s at 1 Mbit/s, every guess with the right freshness bits and a random 24-bit MAC:
    n guesses are expected to pass n / 2^24 times."""
    bench, ctrl, arm_tx, arm_rx = _nodes(key_path, tmp_path)
    spec = SPEC["ArmCmd_Controller"]
    bits = classic_frame_bits(spec.dlc + spec.trailer_bytes, stuffing=False)
    frames = int(10.0 * 1e6 / bits)
    expected = frames / 2 ** spec.mac_bits
    rng = random.Random(2017)
    payload = bytes(cp.Sender(CFG, own_node=BENCH).arm_cmd(CTRL, cp.ArmCommand.ARM).data)
    engine = ctrl.engine_for(BENCH)
    accepted = 0
    for _ in range(frames):
        low = (arm_rx.freshness.latest + 1) & 0xFF
        data = payload + bytes((low,)) + rng.getrandbits(24).to_bytes(3, "big")
        accepted += arm_rx.verify(engine, data).status is AuthStatus.OK
    print(f"\nMAC guessing: {frames} frames of {bits} bits in 10 s, expected acceptances "
          f"{expected:.4f} (24-bit MAC), seen {accepted}")
    assert 80_000 < frames < 110_000 and 0.004 < expected < 0.007
    assert accepted <= 1            # P(2 or more) = 2e-5 at this expectation
    genuine = arm_tx.secure(bench.tx_engine, payload)
    assert arm_rx.verify(engine, genuine).status is AuthStatus.OK   # the stream still works


def test_a_flood_of_bad_frames_never_raises_and_moves_no_state(key_path, tmp_path) -> None:
    bench, ctrl, arm_tx, arm_rx = _nodes(key_path, tmp_path)
    (tmp_path / "imu").mkdir()
    _, ctrl2, _, wrx = _imu_window(key_path, tmp_path / "imu")
    held = HeldPdu(ctrl.add_rx(BENCH, _rx("Setpoint")), cp.Function.SETPOINT)
    engines = engines_of(load_key_file(key_path))
    rng = random.Random(77)
    latest = arm_rx.freshness.latest
    ok = 0
    for _ in range(30_000):
        data = rng.randbytes(rng.randrange(0, 65))
        ok += arm_rx.verify(ctrl.engine_for(BENCH), data).status is AuthStatus.OK
        ok += arm_rx.verify(None, data).status is AuthStatus.OK
        held.hold(data[:6])
        ok += held.release(ctrl.engine_for(BENCH), data[:5]).status is AuthStatus.OK
        wrx.observe(rng.choice((0x104, 0x144, 0x7FF)), data[:8])
        if rng.random() < 0.2:
            ok += wrx.check(ctrl2.engine_for(IMU), data[:4]).status is AuthStatus.OK
        ok += verify_sync(engines, BENCH, data[:8], 0).status is AuthStatus.OK
        ok += ctrl.on_sync(BENCH, data[:8]).status is AuthStatus.OK
    assert ok == 0 and arm_rx.freshness.latest == latest
    frame = arm_tx.secure(bench.tx_engine, bytes((0, 1)))
    assert arm_rx.verify(ctrl.engine_for(BENCH), frame).status is AuthStatus.OK
