"""The attack suite on the bus: the controller and the emulator in a lock-step run of
``hil_demo.toml`` (and ``teleop.toml``) on python-can's virtual bus, with a forger that
holds the published DBC (CRC polynomial, E2E data IDs, the alive counters it hears) but
no key. Each attack is run with authentication off too, where it must succeed: that is
what shows the test can fail.
"""

from __future__ import annotations

import os
import random

import numpy as np
import pytest

import can_protocol as cp
from can_protocol.secoc import auth_table, generate_key_file
from firmware_py.config.auth import AuthConfig
from hil_bench.hil.auth import throwaway_auth
from hil_bench.hil.run import run_hil
from hil_bench.hil.setup import default_scenario
from hil_bench.scenario import load_scenario, scenario_path

T = 2.5
VARIANTS = [pytest.param(False, id="classic"), pytest.param(True, id="fd")]


def _scenario(fd: bool, name: str | None = None):
    sc = default_scenario() if name is None else load_scenario(scenario_path(name))
    if fd:
        import dataclasses
        sc = dataclasses.replace(sc, bus=cp.BusConfig(fd=True))
    return sc


class Forger:
    """Frames at given plant times, built like the genuine ones (valid CRC, the next
    alive counter, sent three times so that the counter's resynchronisation takes one),
    optionally with a trailer of random bytes where the MAC would be."""

    def __init__(self, bus: cp.BusConfig, plan, trailer: bool = False, repeat: int = 3):
        self.tx = cp.Sender(bus, own_node=bus.bench)
        self.bus = bus
        self.plan = sorted(plan, key=lambda p: p[0])
        self.trailer = trailer
        self.repeat = repeat
        self.rng = random.Random(7)
        self.sent = 0
        self._due: list = []

    def __call__(self, t: float):
        while self.plan and self.plan[0][0] <= t + 1e-9:
            _, make = self.plan.pop(0)
            self._due += [make] * self.repeat
        if not self._due:
            return []
        msg = self._due.pop(0)(self.tx, t)
        if self.trailer:
            extra = 9 if self.bus.fd else 4
            msg.data = bytearray(msg.data) + bytearray(self.rng.randbytes(extra))
            msg.dlc = len(msg.data)
        self.sent += 1
        return [msg]


def _estop_at(t0: float):
    sent = []

    def operator(t: float):
        if t >= t0 and not sent:
            sent.append(t)
            tx = cp.Sender(cp.BusConfig(), own_node=cp.BusConfig().bench)
            return [tx.estop(cp.FaultReason.OPERATOR, timestamp=t)]
        return []
    return operator


def _auth(tmp_path, on: bool):
    return throwaway_auth(tmp_path / "auth") if on else None


def _arm(command):
    return lambda tx, t: tx.arm_cmd(tx.config.controller, command, timestamp=t)


@pytest.mark.parametrize("fd", VARIANTS)
@pytest.mark.parametrize("trailer", [False, True], ids=["plain", "random-mac"])
def test_forged_release_and_arm_after_an_estop(tmp_path, fd, trailer):
    sc = _scenario(fd)
    plan = [(1.0, _arm(cp.ArmCommand.RELEASE_ESTOP)), (1.2, _arm(cp.ArmCommand.ARM))]
    forger = Forger(sc.bus or cp.BusConfig(), plan, trailer)
    res = run_hil(sc, duration_s=T, auth=_auth(tmp_path, True), operator=_estop_at(0.5),
                  inject=forger)
    assert forger.sent == 6
    assert res.final_state == "estop"
    after = res.t > 0.55
    assert np.all(res.tau_cmd[after] == 0.0)
    # the drives' output decays with their lag once commanded zero
    assert np.abs(res.tau_applied[res.t > 0.7]).max() < 1e-6


def test_the_forged_release_and_arm_work_without_authentication(tmp_path):
    sc = _scenario(False)
    plan = [(1.0, _arm(cp.ArmCommand.RELEASE_ESTOP)), (1.2, _arm(cp.ArmCommand.ARM))]
    res = run_hil(sc, duration_s=T, operator=_estop_at(0.5),
                  inject=Forger(cp.BusConfig(), plan))
    assert res.final_state == "running"           # the attack the suite must stop
    assert np.abs(res.tau_cmd[res.t > 1.5]).max() > 0.0


def _gyro(tx, t):
    return tx.imu_gyro(30.0, 30.0, 30.0, timestamp=t)


@pytest.mark.parametrize("fd", VARIANTS)
def test_a_forged_gyro_frame(tmp_path, fd):
    """Classic CAN: the frame is used before its window's authenticator, which fails and
    takes the robot to zero torque within the stated bound (20 ms); CAN FD: refused on
    arrival, the robot runs on."""
    sc = _scenario(fd)
    forger = Forger(sc.bus or cp.BusConfig(), [(1.0, _gyro)], repeat=1)
    res = run_hil(sc, duration_s=T, auth=_auth(tmp_path, True), inject=forger)
    if fd:
        assert res.final_state == "running", res.fault_reason
    else:
        assert res.final_state == "fault"
        assert res.fault_reason == "auth:window_bad_mac:Imu"
        # the status frame says why, with a reason code of its own
        assert res.emulator.controller_fault == cp.FaultReason.AUTH
        zero = res.t[(res.t >= 1.0) & np.all(res.tau_cmd == 0.0, axis=1)]
        assert zero.size and zero[0] - 1.0 <= 0.020
        assert np.all(res.tau_cmd[res.t >= zero[0]] == 0.0)


def _fix(tx, t):
    return tx.position_fix(5.0, -3.0, 0.01, 0.0, timestamp=t)


@pytest.mark.parametrize("fd", VARIANTS)
def test_a_forged_position_fix_is_never_fused(tmp_path, fd):
    sc = _scenario(fd, "hil_localizer")
    forger = Forger(sc.bus or cp.BusConfig(), [(1.0, _fix)], repeat=5)
    res = run_hil(sc, duration_s=T, auth=_auth(tmp_path, True), inject=forger)
    # five refused frames within 0.1 s are more than the rejection limit: the stream is
    # no longer trusted (a fault that says so), or the robot runs on
    assert res.final_state == "running" or res.fault_reason.startswith("auth:")
    est_xy = res.meas[:, :2]
    assert np.min(np.hypot(est_xy[:, 0] - 5.0, est_xy[:, 1] + 3.0)) > 4.0


def _setpoint(tx, t):
    return tx.setpoint(tx.config.controller, 0.5, 0.0, timestamp=t)


@pytest.mark.parametrize("auth", [True, False], ids=["auth", "no-auth"])
def test_forged_setpoints_drive_the_teleop_robot_only_without_authentication(tmp_path,
                                                                              auth):
    sc = _scenario(False, "teleop")
    forger = Forger(cp.BusConfig(), [(0.5 + 0.05 * i, _setpoint) for i in range(40)],
                    repeat=1)
    res = run_hil(sc, duration_s=3.0, auth=_auth(tmp_path, auth), inject=forger)
    moved = float(np.hypot(*(res.y[-1, :2] - res.y[0, :2])))
    if auth:
        assert moved < 0.1
    else:
        assert moved > 0.5


@pytest.mark.parametrize("fd", VARIANTS)
def test_replayed_commands_and_steps(tmp_path, fd):
    """A recording of the genuine run's ArmCmd and Step frames, replayed into the same
    session: the arm is refused (stale), the steps tick nothing."""
    sc = _scenario(fd)
    auth = _auth(tmp_path, True)
    first = run_hil(sc, duration_s=0.6, auth=auth, keep_frames=True)
    bus = sc.bus or cp.BusConfig()
    arm_id = cp.frame_id(bus, cp.Function.ARM_CMD, bus.controller)
    step_id = cp.frame_id(bus, cp.Function.STEP, bus.bench)
    arms = [m for m in first.frames if m.arbitration_id == arm_id]
    steps = [m for m in first.frames if m.arbitration_id == step_id][:50]
    assert arms and steps
    queue = [*arms * 3, *steps]
    replay = lambda t: [queue.pop(0)] if queue and t >= 0.3 else []  # noqa: E731
    res = run_hil(sc, duration_s=1.5, auth=auth, operator=_estop_at(0.2), inject=replay)
    assert not queue
    assert res.final_state == "estop"
    assert np.all(res.tau_cmd[res.t > 0.25] == 0.0)


@pytest.mark.parametrize("fd", VARIANTS)
def test_a_flood_of_frames_with_bad_macs(tmp_path, fd):
    """Every step, 20 frames of the contract with random trailers: the controller never
    raises and either runs on genuine frames or ends at zero torque saying why."""
    sc = _scenario(fd)
    table = auth_table(fd=fd)
    ids = [fid for fid, s in table.items() if s.authenticated]
    rng = random.Random(int(os.environ.get("FLOOD_SEED", "3")))

    def flood(t):
        out = []
        for _ in range(20):
            fid = rng.choice(ids)
            n = rng.choice([table[fid].dlc, table[fid].dlc + table[fid].trailer_bytes, 8])
            out.append(cp_message(fid, rng.randbytes(n), fd))
        return out

    res = run_hil(sc, duration_s=1.5, auth=_auth(tmp_path, True), inject=flood)
    assert res.final_state in ("running", "fault")
    if res.final_state == "fault":
        # a covered frame (classic CAN) reaches the E2E check before its window fails
        assert res.fault_reason.split(":")[0] in ("auth", "e2e")
        assert np.all(res.tau_cmd[-10:] == 0.0)


def cp_message(fid: int, data: bytes, fd: bool):
    import can
    return can.Message(arbitration_id=fid, data=data, is_extended_id=False, is_fd=fd)


def test_genuine_demo_unchanged_in_outcome(tmp_path):
    sc = default_scenario()
    plain = run_hil(sc, duration_s=6.0)
    secured = run_hil(sc, duration_s=6.0, auth=_auth(tmp_path, True))
    tail = lambda r: float(np.sqrt(np.mean(r.pos_err[3 * len(r.t) // 4:] ** 2)))  # noqa: E731
    assert secured.final_state == plain.final_state == "running"
    assert tail(secured) <= 1.05 * tail(plain)


def test_the_genuine_frames_all_verify(tmp_path):
    """Nothing of the genuine run is refused at either end once the syncs are in."""
    res = run_hil(default_scenario(), duration_s=1.0, auth=_auth(tmp_path, True))
    assert res.final_state == "running"
    for end in ("controller", "bench"):
        counts = res.auth[end]
        assert counts["ok"] > 50
        assert counts.get("bad_mac", 0) == counts.get("stale", 0) == 0
        assert counts.get("unauthenticated", 0) == 0
    assert res.auth["bench_stops"] == []


def test_yesterdays_recording_is_refused_today(tmp_path):
    """Two sessions with the same key and freshness folders (a restart of every node in
    between): the first session's commands and setpoints replayed into the second are
    refused, and its E-stop (which needs no MAC) is the only frame that acts."""
    key = tmp_path / "bus.key"
    generate_key_file(key)

    auth = AuthConfig(enabled=True, key_file=str(key), state_dir=str(tmp_path / "fresh"),
                      create_state=True)
    sc = _scenario(False, "teleop")
    op = Forger(cp.BusConfig(), [(0.3 + 0.05 * i, _setpoint) for i in range(10)], repeat=1)

    # the operator's setpoints of yesterday (secured by the bench, as genuine ones are)
    yesterday = run_hil(sc, duration_s=1.0, auth=auth, operator=op, keep_frames=True)
    bus = cp.BusConfig()
    wanted = {cp.frame_id(bus, f, bus.controller) for f in (cp.Function.ARM_CMD,
                                                              cp.Function.SETPOINT)}
    wanted |= {0x400 | bus.bench, 0x440 | bus.bench}     # its PDUs and syncs
    recording = [m for m in yesterday.frames if m.arbitration_id in wanted]
    assert len(recording) > 10
    queue = list(recording)
    replay = lambda t: [queue.pop(0)] if queue and t >= 0.2 else []  # noqa: E731
    today = run_hil(sc, duration_s=2.0, auth=auth, inject=replay)
    assert not queue
    # no replayed setpoint reached the law: its reference never moved
    assert np.max(np.hypot(*(today.ref[:, :2] - today.ref[0, :2]).T)) < 1e-9
    refused = today.auth["controller"]
    assert refused.get("stale", 0) + refused.get("bad_mac", 0) >= 10
    # the refusals are over the rejection limit: a fault that says so (zero torque), or
    # the robot runs on
    assert today.final_state == "running" or today.fault_reason.startswith("auth:")
