"""Admission folded into the router's routes (can_protocol/secoc/routes.py) against the
node's own admission in front of a plain router: the same frames in, with forged,
replayed, truncated and flipped ones among them, give the same values, rejections,
outcome counts and events."""

from __future__ import annotations

import random
from pathlib import Path

import can
import pytest

import can_protocol as cp
from can_protocol.secoc import AuthStatus, generate_key_file, load_key_file
from can_protocol.secoc.node import SecureNode
from can_protocol.secoc.node_parts import make_message

BENCH_ROLES = ("Bench", "MotorCtrl0", "MotorCtrl1", "Imu", "Localizer")


class _End:
    """One controller-side receive: a secure node and a router, with what they saw."""

    def __init__(self, bus: cp.BusConfig, ring, folder: Path, gated: bool) -> None:
        self.node = SecureNode(["Controller"], bus, ring, folder, create=True)
        self.rx = cp.Receiver(bus)
        self.values: list[tuple] = []
        self.rejected: list[str] = []
        self.router = cp.Router(
            self.rx, {tuple: lambda v, now: self.values.append((type(v).__name__, *v))},
            lambda exc, now: self.rejected.append(exc.reason.value),
            gate=self.node if gated else None)
        self.gated = gated

    def take(self, msgs: list[can.Message], one_by_one: bool) -> None:
        msgs = [_copy(m) for m in msgs]
        if not self.gated:
            msgs = self.node.admit_all(msgs)
        if one_by_one:
            for m in msgs:
                self.router.handle(m, 0.0)
        else:
            self.router.handle_all(msgs, 0.0)

    def seen(self) -> tuple:
        return (self.values, self.rejected, dict(self.node.counts),
                [(e.status, e.sender, e.message, e.frames) for e in self.node.drain()],
                self.rx.rejections)


def _copy(m: can.Message) -> can.Message:
    c = make_message(m.arbitration_id, bytes(m.data), m.is_fd, m.timestamp)
    c.is_extended_id = m.is_extended_id
    c.dlc = m.dlc
    return c


def _mutant(rng: random.Random, m: can.Message, earlier: list[can.Message]) -> can.Message:
    c = _copy(m)
    kind = rng.randrange(6)
    if kind == 0 and c.data:                                  # a bit flipped anywhere
        i = rng.randrange(len(c.data))
        c.data[i] ^= 1 << rng.randrange(8)
    elif kind == 1 and c.data:                                # truncated
        c.data = c.data[:-1]
        c.dlc = len(c.data)
    elif kind == 2 and earlier:                               # replayed
        return _copy(rng.choice(earlier))
    elif kind == 3:                                           # the other id length
        c.is_extended_id = True
    elif kind == 4 and c.data:                                # the FV byte moved on
        end = len(c.data)
        c.data[min(end - 1, rng.randrange(end))] = rng.randrange(256)
    # kind 5: the genuine frame twice
    return c


@pytest.mark.parametrize("one_by_one", [False, True], ids=["handle_all", "handle"])
@pytest.mark.parametrize("fd", [False, True], ids=["classic", "fd"])
def test_routed_admission_agrees_with_the_nodes_admission(tmp_path, fd, one_by_one):
    key = tmp_path / "bus.key"
    generate_key_file(key)
    ring = load_key_file(key)
    bus = cp.BusConfig(fd=fd)
    bench = SecureNode(BENCH_ROLES, bus, ring, tmp_path / "bench", create=True)
    ends = [_End(bus, ring, tmp_path / name, gated) for name, gated in
            (("plain", False), ("gated", True))]
    tx = cp.Sender(bus, own_node=bus.bench)
    imu = cp.Sender(bus, own_node=bus.imu)
    motor = cp.Sender(bus, own_node=bus.motors[0])
    rng = random.Random(20261225)
    earlier: list[can.Message] = []
    periods = [bench.start()]
    for k in range(240):
        frames = bench.protect([imu.imu_gyro(0.1, 0.2, 0.3 + k * 1e-3),
                                imu.imu_accel(0.0, 0.0, -9.81),
                                motor.encoder(bus.motors[0], 0.01 * k, 0.5),
                                tx.step(k, k * 2000)]
                               + ([tx.arm_cmd(bus.controller, cp.ArmCommand.ARM)]
                                  if k % 40 == 7 else [])) + bench.end_period()
        batch = []
        for m in frames:
            if k > 2 and rng.random() < 0.15:
                batch.append(_mutant(rng, m, earlier))
                if rng.random() < 0.5:
                    continue                                   # lost
            batch.append(m)
        earlier += frames
        periods.append(batch)
    for batch in periods:
        for end in ends:
            end.take(batch, one_by_one)
    plain, gated = (end.seen() for end in ends)
    assert len(plain[0]) > 500                 # most genuine frames got through
    assert plain[2].get(AuthStatus.BAD_MAC, 0) + plain[2].get(AuthStatus.STALE, 0) > 10
    assert gated == plain


@pytest.mark.parametrize("fd", [False, True], ids=["classic", "fd"])
def test_protect_in_place_sends_what_the_copying_form_sends(tmp_path, fd):
    """The controller's frames get their trailer in the frame itself (``in_place``): the
    same frames on the bus as new ones made for them, a frame whose data is ``bytes``
    (not python-can's bytearray) included, and the copying form leaves its input alone."""
    key = tmp_path / "bus.key"
    generate_key_file(key)
    ring = load_key_file(key)
    bus = cp.BusConfig(fd=fd)
    nodes = [SecureNode(["Controller"], bus, ring, tmp_path / name, create=True)
             for name in ("copying", "in_place")]
    tx = cp.Sender(bus, own_node=bus.controller)

    sent = [[], []]
    for k in range(40):
        made = [tx.torque_cmd(bus.motors[0], 0.01 * k), tx.torque_cmd(bus.motors[1], -0.01 * k),
                tx.arm_cmd(bus.motors[0], cp.ArmCommand.ARM)]
        if k % 5 == 0:
            made[1].data = bytes(made[1].data)
        twin = [_copy(m) for m in made]
        before = [bytes(m.data) for m in twin]
        copied = nodes[0].protect(twin)
        assert [bytes(m.data) for m in twin] == before
        sent[0].append([(m.arbitration_id, bytes(m.data), m.dlc, m.is_fd) for m in copied])
        placed = nodes[1].protect(made, in_place=True)
        assert all(a is b for a, b in zip(placed, made, strict=False))
        sent[1].append([(m.arbitration_id, bytes(m.data), m.dlc, m.is_fd) for m in placed])
    assert sent[0] == sent[1]
    # the trailers were added: every frame's on CAN FD, the ArmCmd's on classic CAN (the
    # torque streams are covered by their window there)
    grown = [len(f[1]) > len(b) for f, b in zip(sent[0][-1], before, strict=True)]
    assert grown == [fd, fd, True]
