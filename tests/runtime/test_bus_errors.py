"""Opening a SocketCAN bus where there is none: a message naming SocketCAN, the channel
and what to do, not a bare ``[Errno 97]``."""

from __future__ import annotations

import errno

import can
import pytest

from firmware_py.runtime import bus as bus_module
from firmware_py.runtime.bus import BusUnavailable, make_bus, socketcan_hint


@pytest.mark.parametrize("code,expect", [
    (errno.EAFNOSUPPORT, ("this kernel has no SocketCAN", "sudo modprobe can_raw vcan",
                          "sudo ip link add dev can0 type vcan", "hil-bench vm run -- ...")),
    (errno.ENODEV, ("no such CAN interface", "sudo ip link add dev can0 type vcan")),
    (errno.ENETDOWN, ("the interface is down", "sudo ip link set up can0")),
])
def test_each_socketcan_failure_says_what_to_do(code: int, expect: tuple[str, ...]) -> None:
    line = socketcan_hint(OSError(code, "x"), "can0")
    assert line.startswith("socketcan channel 'can0': ") and "\n" not in line
    for text in expect:
        assert text in line


def test_make_bus_turns_the_oserror_into_bus_unavailable(monkeypatch) -> None:
    def no_can(**kwargs):
        raise OSError(errno.EAFNOSUPPORT, "Address family not supported by protocol")

    monkeypatch.setattr(bus_module.can, "Bus", no_can)
    with pytest.raises(BusUnavailable) as err:
        make_bus("socketcan", "vcan3")
    assert err.value.errno == errno.EAFNOSUPPORT and isinstance(err.value, OSError)
    assert "socketcan channel 'vcan3': this kernel has no SocketCAN" in str(err.value)
    assert can.Bus is no_can
