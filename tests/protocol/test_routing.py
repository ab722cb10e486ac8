"""``can_protocol.Router``, the routed receive of both ends: an accepted frame to its
handler, any other through the receiver's general path, integrity rejections to
``on_reject``, frames of no contract dropped, a raw framing ahead of the receiver; and
``handle`` / ``handle_all`` / the general path alone agree frame for frame."""

from __future__ import annotations

import doctest
import random

import can
import pytest

import can_protocol as cp
from can_protocol import routing

CFG = cp.BusConfig()


class _End:
    """A router over a fresh receiver that records what reaches its callbacks."""

    def __init__(self, raw_ids: tuple[int, ...] = (), raw_extended: bool = False) -> None:
        self.rx = cp.Receiver(CFG)
        self.seen: list[tuple[str, object, float]] = []
        handlers = {cp.ImuGyro: lambda v, now: self.seen.append(("gyro", v, now)),
                    cp.ArmCmd: lambda v, now: self.seen.append(("arm", v, now))}
        raw = (lambda m, now: self.seen.append(("raw", m.arbitration_id, now))) \
            if raw_ids else None
        self.router = cp.Router(self.rx, handlers,
                                lambda exc, now: self.seen.append(("reject", exc.reason, now)),
                                raw_ids=raw_ids, raw_extended=raw_extended, raw=raw)


def _corrupt(msg: can.Message) -> can.Message:
    return can.Message(arbitration_id=msg.arbitration_id, is_extended_id=False,
                       data=bytes([msg.data[0] ^ 1]) + bytes(msg.data[1:]))


def test_an_accepted_frame_reaches_its_handler_with_its_time() -> None:
    end, tx = _End(), cp.Sender(CFG, own_node=CFG.imu)
    end.router.handle(tx.imu_gyro(0.1, -0.2, 0.3), 1.5)
    assert len(end.seen) == 1
    kind, value, now = end.seen[0]
    assert kind == "gyro" and now == 1.5
    assert (value.wx, value.wy, value.wz) == pytest.approx((0.1, -0.2, 0.3), abs=1e-3)
    assert end.rx.accepted == 1


def test_integrity_rejections_go_to_on_reject_and_foreign_frames_are_dropped() -> None:
    end, tx = _End(), cp.Sender(CFG, own_node=CFG.imu)
    first = tx.imu_gyro(0.0, 0.0, 0.0)
    end.router.handle(first, 0.0)
    end.router.handle(first, 0.1)                                  # the counter repeats
    end.router.handle(_corrupt(tx.imu_gyro(0.0, 0.0, 0.0)), 0.2)
    end.router.handle(can.Message(arbitration_id=0x5A5, data=b"\x00" * 8,
                                  is_extended_id=False), 0.3)      # no stream: dropped
    assert [s[0] for s in end.seen] == ["gyro", "reject", "reject"]
    assert end.seen[1][1:] == (cp.RejectReason.COUNTER_REPEAT, 0.1)
    assert end.seen[2][1:] == (cp.RejectReason.CRC, 0.2)
    assert end.rx.rejections[cp.RejectReason.UNKNOWN_ID] == 1     # counted, not reported


def test_a_value_without_a_handler_is_dropped() -> None:
    end, tx = _End(), cp.Sender(CFG, own_node=CFG.imu)
    end.router.handle(tx.imu_accel(0.0, 0.0, 9.81), 0.0)
    assert end.seen == [] and end.rx.accepted == 1


def test_raw_ids_go_to_the_raw_handler_only_with_their_id_length() -> None:
    tx = cp.Sender(CFG, own_node=CFG.imu)
    gyro = tx.imu_gyro(0.0, 0.0, 0.0)
    end = _End(raw_ids=(gyro.arbitration_id,), raw_extended=True)
    ext = can.Message(arbitration_id=gyro.arbitration_id, data=b"\x01\x02",
                      is_extended_id=True)
    end.router.handle(ext, 0.0)
    end.router.handle(gyro, 0.1)                  # the same number on 11 bits: the contract's
    end.router.handle_all([ext], 0.2)
    assert [s[0] for s in end.seen] == ["raw", "gyro", "raw"]
    with pytest.raises(ValueError, match="raw handler"):
        cp.Router(cp.Receiver(CFG), {}, lambda exc, now: None, raw_ids=(1,))


def _traffic(seed: int) -> list[can.Message]:
    """Gyro and arm frames, about one in five repeated, corrupted or foreign."""
    rng = random.Random(seed)
    imu, bench = cp.Sender(CFG, own_node=CFG.imu), cp.Sender(CFG, own_node=CFG.bench)
    out: list[can.Message] = []
    for k in range(300):
        msg = imu.imu_gyro(0.01 * k, 0.0, 0.0) if k % 3 else \
            bench.arm_cmd(CFG.controller, cp.ArmCommand.ARM)
        r = rng.random()
        if r < 0.07:
            out += [msg, msg]
        elif r < 0.14:
            out.append(_corrupt(msg))
        elif r < 0.2:
            out.append(can.Message(arbitration_id=msg.arbitration_id, data=msg.data,
                                   is_extended_id=True))
        else:
            out.append(msg)
    return out


def test_handle_handle_all_and_the_general_path_agree() -> None:
    frames = _traffic(seed=3)
    one, many, general = _End(), _End(), _End()
    general.router.routes.clear()                 # every frame through Receiver.decode
    for k, msg in enumerate(frames):
        one.router.handle(msg, 0.001 * k)
        general.router.handle(msg, 0.001 * k)
    many.router.handle_all(frames[:150], 0.0)
    many.router.handle_all(frames[150:], 0.0)
    assert [s[:2] for s in one.seen] == [s[:2] for s in general.seen] == \
        [s[:2] for s in many.seen]
    assert {s[0] for s in one.seen} == {"gyro", "arm", "reject"}
    assert one.rx.rejections == general.rx.rejections == many.rx.rejections
    assert one.rx.accepted == general.rx.accepted == many.rx.accepted > 200


def test_module_doctest() -> None:
    failed, attempted = doctest.testmod(routing)
    assert attempted > 0 and failed == 0
