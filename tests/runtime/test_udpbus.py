"""``udp_multicast`` through the project's bus factory: processes on one computer on one
bus, each without its own frames looped back."""

from __future__ import annotations

import random
import time

import can
import pytest

from firmware_py.runtime.bus import INTERFACES, make_bus
from firmware_py.runtime.udpbus import split_channel


def _channel() -> str:
    return f"239.74.163.2:{random.randint(44000, 44999)}"


def _open_pair(channel: str):
    try:
        return make_bus("udp_multicast", channel), make_bus("udp_multicast", channel)
    except (can.CanError, OSError) as exc:
        pytest.skip(f"udp_multicast unavailable here: {exc}")


def test_the_channel_names_group_and_port() -> None:
    assert "udp_multicast" in INTERFACES
    assert split_channel("239.74.163.2:43200") == ("239.74.163.2", 43200)
    assert split_channel("239.74.163.2") == ("239.74.163.2", 43113)
    assert split_channel("[ff15:7079:7468:6f6e:6465:6d6f:6d63:6173]:43201") == (
        "ff15:7079:7468:6f6e:6465:6d6f:6d63:6173", 43201)
    assert split_channel("ff15:7079:7468:6f6e:6465:6d6f:6d63:6173")[1] == 43113


def test_a_bus_hears_the_other_and_not_itself() -> None:
    a, b = _open_pair(_channel())
    try:
        if b.recv(timeout=0.0) is not None:
            pytest.skip("another sender on this port")
        sent = [can.Message(arbitration_id=0x40 + i, data=bytes([i, i]), is_extended_id=False)
                for i in range(5)]
        for m in sent:
            a.send(m)
        got = [b.recv(timeout=1.0) for _ in sent]
        if any(m is None for m in got):
            pytest.skip("udp_multicast does not deliver on this host")
        assert [(m.arbitration_id, bytes(m.data)) for m in got] == [
            (m.arbitration_id, bytes(m.data)) for m in sent]
        assert all(m.is_rx for m in got)
        assert a.recv(timeout=0.2) is None          # its own copies were dropped
        assert not a._sent                          # and forgotten
        b.send(can.Message(arbitration_id=0x55, data=b"\x07", is_extended_id=False))
        back = a.recv(timeout=1.0)
        assert back is not None and back.arbitration_id == 0x55
    finally:
        a.shutdown()
        b.shutdown()


def test_receive_own_messages_is_refused_clearly() -> None:
    with pytest.raises(can.CanInterfaceNotImplementedError):
        make_bus("udp_multicast", _channel(), receive_own_messages=True)


def test_a_poll_reads_past_its_own_copies_and_filtered_frames() -> None:
    """``recv(timeout=0)`` returns None only when nothing is queued: a real-time reader
    takes None for an empty queue (can_protocol.rxwait), so neither a looped-back copy
    of our own frame nor a frame the filters drop may end a poll early."""
    channel = _channel()
    try:
        a = make_bus("udp_multicast", channel, can_filters=[{"can_id": 0x55, "can_mask": 0x7FF}])
        b = make_bus("udp_multicast", channel)
    except (can.CanError, OSError) as exc:
        pytest.skip(f"udp_multicast unavailable here: {exc}")
    try:
        a.send(can.Message(arbitration_id=0x41, data=b"\x01", is_extended_id=False))
        b.send(can.Message(arbitration_id=0x66, data=b"\x02", is_extended_id=False))
        b.send(can.Message(arbitration_id=0x55, data=b"\x03", is_extended_id=False))
        first = b.recv(timeout=1.0)
        if first is None:
            pytest.skip("udp_multicast does not deliver on this host")
        time.sleep(0.2)                  # all three queued at a
        got = a.recv(timeout=0.0)
        assert got is not None and got.arbitration_id == 0x55
        assert a.recv(timeout=0.0) is None
    finally:
        a.shutdown()
        b.shutdown()


def test_a_stray_datagram_is_counted_and_dropped_not_a_bus_error(caplog) -> None:
    """Anything sent to the group's port that is no frame (a port scan, another program's
    datagram) is dropped like a malformed frame on SocketCAN: the frames behind it come
    through and the bus stays up (python-can's own bus raises CanOperationError, which a
    controller takes for a lost bus: bus_error)."""
    import socket

    channel = _channel()
    a, b = _open_pair(channel)
    group, port = split_channel(channel)
    raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    raw.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 0)
    try:
        for junk in (b"hello", b"\x93\x01\x02\x03", b"\xc1"):
            raw.sendto(junk, (group, port))
        a.send(can.Message(arbitration_id=0x42, data=b"\x05", is_extended_id=False))
        with caplog.at_level("WARNING", logger="firmware_py.runtime.udpbus"):
            got = b.recv(timeout=1.0)
        if got is None and b.malformed == 0:
            pytest.skip("udp_multicast does not deliver on this host")
        assert got is not None and got.arbitration_id == 0x42
        assert b.malformed == 3
        assert caplog.text.count("dropped a datagram that is no CAN frame") == 1
    finally:
        raw.close()
        a.shutdown()
        b.shutdown()
