"""Buses for the bench's command-line tools: the project's one factory.

The factory lives with the controller (:mod:`firmware_py.runtime.bus`), which never
imports the bench; the bench uses the same one, so both sides open buses identically
(``virtual`` or ``socketcan``, always ``ignore_config=True``).
"""

from __future__ import annotations

import errno

from firmware_py.runtime.bus import INTERFACES, BusSpecError, add_bus_arguments, make_bus

__all__ = ["INTERFACES", "BusSpecError", "make_bus", "add_bus_arguments", "bus_error_text"]


def bus_error_text(interface: str, channel: str, exc: BaseException) -> str:
    """One line for a bus that did not open: the interface, the channel, what to do."""
    code = getattr(exc, "errno", None)
    if interface == "socketcan" and code == errno.EAFNOSUPPORT:
        return (f"cannot open socketcan channel {channel}: this kernel has no SocketCAN "
                "(load the can and can_raw modules, or run under `hil-bench vm run`)")
    if interface == "socketcan" and code == errno.ENODEV:
        return (f"cannot open socketcan channel {channel}: no such CAN interface (a "
                f"virtual one: ip link add dev {channel} type vcan && ip link set up "
                f"{channel})")
    return f"cannot open {interface} channel {channel}: {exc}"
