"""``Receiver.routes`` (an id's accepting decoder and handler), ``Dispatcher.handler_for``
and ``Sender.torque_cmds``: the fast receive and send paths, against the general ones."""

from __future__ import annotations

import can
import pytest

import can_protocol as cp

CFG = cp.BusConfig()


def _outcome(fn, msg):
    try:
        return fn(msg)
    except cp.FrameRejected as exc:
        return ("rejected", exc.reason)


def test_a_route_decodes_as_decode_and_leaves_a_rejection_to_it() -> None:
    tx = cp.Sender(CFG, own_node=CFG.bench)
    routed, plain = cp.Receiver(CFG), cp.Receiver(CFG)
    routes = routed.routes(lambda kind: kind)          # the handler: the frame type itself
    gyro = tx.imu_gyro(0.1, -0.2, 0.3)
    fid = gyro.arbitration_id
    decoder, handler = routes[fid]
    assert handler is cp.ImuGyro
    assert decoder(gyro) == plain.decode(gyro)
    assert routed.accepted == plain.accepted == 1
    # a repeated counter, a corrupted CRC, a remote and an extended frame: None, nothing
    # changed, and the full path then finds and counts the rejection
    bad_crc = can.Message(arbitration_id=fid, data=bytes([gyro.data[0] ^ 1]) + gyro.data[1:],
                          is_extended_id=False)
    remote = can.Message(arbitration_id=fid, is_remote_frame=True, dlc=8, is_extended_id=False)
    extended = can.Message(arbitration_id=fid, data=gyro.data, is_extended_id=True)
    for msg in (gyro, bad_crc, remote, extended):
        assert decoder(msg) is None
        assert _outcome(routed.decode, msg) == _outcome(plain.decode, msg)
    assert routed.accepted == plain.accepted == 1
    assert routed.rejections == plain.rejections
    assert sum(routed.rejections.values()) == 4
    nxt = tx.imu_gyro(0.0, 0.0, 0.0)
    assert decoder(nxt) == plain.decode(nxt)
    assert routed.accepted == plain.accepted == 2


def test_routes_cover_every_id_and_read_the_changed_counter_tolerance() -> None:
    rx = cp.Receiver(CFG, max_delta=1)
    routes = rx.routes(lambda kind: None)
    assert set(routes) == {fid for _, _, fid in cp.id_table(CFG)}
    tx = cp.Sender(CFG, own_node=CFG.bench)
    first = tx.imu_accel(0.0, 0.0, 9.81)
    tx.imu_accel(0.0, 0.0, 9.81)                       # lost: the counter jumps by 2
    third = tx.imu_accel(0.0, 0.0, 9.81)
    decoder = routes[first.arbitration_id][0]
    assert decoder(first) is not None
    assert decoder(third) is None                      # a jump of 2 > max_delta 1
    rx.max_delta = 3                                   # the route built before sees it
    assert decoder(third) is not None


def test_handler_for_is_what_route_calls() -> None:
    seen = []

    def take(value, now):
        seen.append(value)

    dispatcher = cp.Dispatcher({tuple: take})
    assert dispatcher.handler_for(cp.ImuGyro) is take      # the nearest base class
    assert dispatcher.handler_for(int) is None
    dispatcher.route((1, 2), 0.0)
    assert seen == [(1, 2)]


def test_torque_cmds_are_torque_cmd_node_by_node() -> None:
    one, many = cp.Sender(CFG, own_node=CFG.controller), cp.Sender(CFG, own_node=CFG.controller)
    nodes = list(CFG.motors)
    for k in range(20):
        torques = [0.01 * k, -0.02 * k]
        mode = cp.TorqueMode.TORQUE if k % 3 else cp.TorqueMode.IDLE
        expected = [one.torque_cmd(n, tau, mode, k * 0.002)
                    for n, tau in zip(nodes, torques, strict=True)]
        got = many.torque_cmds(nodes, torques, mode, k * 0.002)
        assert [(m.arbitration_id, bytes(m.data), m.timestamp, m.dlc) for m in got] == \
            [(m.arbitration_id, bytes(m.data), m.timestamp, m.dlc) for m in expected]
    with pytest.raises(ValueError):
        many.torque_cmds(nodes, [0.0])
    with pytest.raises(cp.EncodeError):
        many.torque_cmds(nodes, [0.0, 99.0])               # out of the DBC's range
