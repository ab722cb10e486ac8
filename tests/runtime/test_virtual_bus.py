"""The project's virtual bus (firmware_py.runtime.bus): python-can's frames, cheaper."""

from __future__ import annotations

import threading
import time

import can

from firmware_py.runtime.bus import make_bus


def _fields(m: can.Message) -> tuple:
    return (m.timestamp, m.arbitration_id, m.is_extended_id, m.dlc, bytes(m.data), m.is_rx,
            m.channel)


def test_frames_are_those_of_python_can_virtual_bus() -> None:
    ours_a = make_bus("virtual", "vb-same-ours", preserve_timestamps=True)
    ours_b = make_bus("virtual", "vb-same-ours", preserve_timestamps=True)
    ref_a = can.Bus(interface="virtual", channel="vb-same-ref", preserve_timestamps=True,
                    ignore_config=True)
    ref_b = can.Bus(interface="virtual", channel="vb-same-ref", preserve_timestamps=True,
                    ignore_config=True)
    try:
        for i in range(5):
            msg = can.Message(timestamp=0.25 * i, arbitration_id=0x100 + i, is_extended_id=False,
                              data=bytes([i, 2 * i, 3]))
            ours_a.send(msg)
            ref_a.send(msg)
        got = ours_b.drain()
        ref = [ref_b.recv(timeout=0.0) for _ in range(5)]
        assert [_fields(m)[:6] for m in got] == [_fields(m)[:6] for m in ref]
        assert ours_b.recv(timeout=0.0) is None
        # the sender's own frame object is not handed out: a receiver may not alias it
        assert all(m is not msg for m in got)
    finally:
        for b in (ours_a, ours_b, ref_a, ref_b):
            b.shutdown()


def test_a_blocked_receive_is_woken_by_a_send() -> None:
    tx = make_bus("virtual", "vb-wake")
    rx = make_bus("virtual", "vb-wake")
    got: list[can.Message | None] = []
    waiting = threading.Event()

    def receiver() -> None:
        waiting.set()
        got.append(rx.recv(timeout=10.0))

    th = threading.Thread(target=receiver, daemon=True)
    try:
        th.start()
        waiting.wait(5.0)
        time.sleep(0.2)                     # the receiver is now blocked in recv
        t0 = time.monotonic()
        tx.send(can.Message(arbitration_id=0x123, is_extended_id=False, data=b"\x01"))
        th.join(timeout=10.0)
        assert not th.is_alive()
        assert got and got[0] is not None and got[0].arbitration_id == 0x123
        assert time.monotonic() - t0 < 5.0   # woken by the send, not by its timeout
    finally:
        tx.shutdown()
        rx.shutdown()


def _all_fields(m: can.Message) -> tuple:
    return (m.timestamp, m.arbitration_id, m.is_extended_id, m.is_remote_frame,
            m.is_error_frame, m.channel, m.dlc, bytes(m.data), type(m.data), m.is_fd,
            m.is_rx, m.bitrate_switch, m.error_state_indicator)


def test_send_all_delivers_what_send_does() -> None:
    one_a = make_bus("virtual", "vb-all-one", preserve_timestamps=True)
    one_b = make_bus("virtual", "vb-all-one", preserve_timestamps=True)
    all_a = make_bus("virtual", "vb-all-all", preserve_timestamps=True)
    all_b = make_bus("virtual", "vb-all-all", preserve_timestamps=True)
    msgs = [can.Message(timestamp=0.5 * i, arbitration_id=0x20 + i, is_extended_id=i == 2,
                        data=bytes(range(i)), is_fd=i == 3, bitrate_switch=i == 3)
            for i in range(5)]
    msgs.append(can.Message(arbitration_id=0x7, is_remote_frame=True, dlc=2))
    try:
        for m in msgs:
            one_a.send(m)
        all_a.send_all(msgs)
        got_one, got_all = one_b.drain(), all_b.drain()
        strip = [_all_fields(m)[:5] + _all_fields(m)[6:] for m in got_one]
        assert [_all_fields(m)[:5] + _all_fields(m)[6:] for m in got_all] == strip
        assert {m.channel for m in got_all} == {"vb-all-all"}
        assert all(m.is_rx for m in got_all)
        assert all(a is not b for a, b in zip(got_all, msgs, strict=True))
        assert all(a.data is not b.data for a, b in zip(got_all, msgs, strict=True))
        assert all_a.drain() == [] and one_a.drain() == []     # not its own frames
    finally:
        for b in (one_a, one_b, all_a, all_b):
            b.shutdown()


def test_copies_have_every_field_of_python_cans() -> None:
    ours_a = make_bus("virtual", "vb-fields-ours", preserve_timestamps=True)
    ours_b = make_bus("virtual", "vb-fields-ours", preserve_timestamps=True)
    ref_a = can.Bus(interface="virtual", channel="vb-fields-ours", preserve_timestamps=True,
                    ignore_config=True)
    msgs = [can.Message(timestamp=1.5, arbitration_id=0x123, is_extended_id=False,
                        data=b"\x01\x02", is_fd=True, bitrate_switch=True,
                        error_state_indicator=True),
            can.Message(arbitration_id=0x5, is_remote_frame=True, dlc=3),
            can.Message(arbitration_id=0x1ABCDE, is_error_frame=True, data=b"\x09")]
    try:
        for m in msgs:
            ours_a.send(m)
            ref_a.send(m)          # python-can's own bus on the same channel: deepcopy
        got = ours_b.drain()
        assert [_all_fields(m) for m in got[0::2]] == [_all_fields(m) for m in got[1::2]]
    finally:
        for b in (ours_a, ours_b, ref_a):
            b.shutdown()


def test_a_sender_blocked_on_a_full_queue_is_woken_by_drain_and_by_a_poll() -> None:
    tx = make_bus("virtual", "vb-full")
    rx = make_bus("virtual", "vb-full", rx_queue_size=1)
    sent = threading.Event()
    try:
        for take in (rx.drain, lambda: rx.recv(timeout=0.0)):
            tx.send(can.Message(arbitration_id=0x1, is_extended_id=False))   # fills it
            sent.clear()

            def sender() -> None:
                tx.send(can.Message(arbitration_id=0x2, is_extended_id=False), timeout=10.0)
                sent.set()

            th = threading.Thread(target=sender, daemon=True)
            th.start()
            time.sleep(0.2)                  # the sender now waits for room
            assert not sent.is_set()
            first = take()
            assert sent.wait(5.0)            # woken by the take, not by its timeout
            th.join(timeout=5.0)
            got = rx.drain()
            ids = [m.arbitration_id for m in (first if isinstance(first, list) else [first])]
            assert ids + [m.arbitration_id for m in got] == [0x1, 0x2]
    finally:
        tx.shutdown()
        rx.shutdown()


def test_send_all_with_own_messages_and_on_a_bounded_queue() -> None:
    msgs = [can.Message(timestamp=0.1 * i, arbitration_id=0x30 + i, is_extended_id=False,
                        data=[i]) for i in range(3)]
    for size in (0, 8):
        one_a = make_bus("virtual", f"vb-own-one-{size}", preserve_timestamps=True,
                         receive_own_messages=True, rx_queue_size=size)
        one_b = make_bus("virtual", f"vb-own-one-{size}", preserve_timestamps=True)
        all_a = make_bus("virtual", f"vb-own-all-{size}", preserve_timestamps=True,
                         receive_own_messages=True, rx_queue_size=size)
        all_b = make_bus("virtual", f"vb-own-all-{size}", preserve_timestamps=True)
        try:
            for m in msgs:
                one_a.send(m)
            all_a.send_all(msgs)
            for x, y, rx in ((one_a, all_a, False), (one_b, all_b, True)):
                got_x, got_y = x.drain(), y.drain()
                assert len(got_x) == 3
                assert [_all_fields(m)[:5] + _all_fields(m)[6:] for m in got_x] == \
                    [_all_fields(m)[:5] + _all_fields(m)[6:] for m in got_y]
                assert all(m.is_rx is rx for m in got_y)     # own copies: not received
        finally:
            for b in (one_a, one_b, all_a, all_b):
                b.shutdown()
