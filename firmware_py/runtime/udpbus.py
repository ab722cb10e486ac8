"""python-can's ``udp_multicast`` bus without its own frames: several processes on one
computer on one bus, where there is no kernel CAN interface (no vcan).

IP multicast loops every datagram back to every socket of the group on the sending host,
the sender's own included, and all of them send from the same port, so python-can's
:class:`~can.interfaces.udp_multicast.UdpMulticastBus` hands a process its own frames
back as received (it refuses ``receive_own_messages=True`` but cannot keep them out).
A CAN controller never receives its own frames; a recorder would write them twice. This
bus remembers the datagrams it sent (the last ``MEMORY``) and drops the first received
copy of each. Receive stamps are the kernel's (``SO_TIMESTAMPNS``, the wall clock, as on
SocketCAN); filters are applied in Python, each poll reading on past the frames they
drop. A datagram that is no frame (anything else sent to the group's port: it is open
to every program on the computer) is counted (:attr:`OwnlessUdpMulticastBus.malformed`),
logged once and dropped, as SocketCAN never hands over a malformed frame; python-can's
own bus raises ``CanOperationError`` there, which a controller takes for a lost bus.
The channel is ``GROUP`` or ``GROUP:PORT`` (IPv6: ``[GROUP]:PORT``): on
Linux a socket bound to a port receives every group joined on it, so two buses apart
need two ports, not only two groups.
"""

from __future__ import annotations

import logging
import re
import time
from collections import Counter, deque
from typing import Any

import can
from can.interfaces.udp_multicast import UdpMulticastBus
from can.interfaces.udp_multicast.utils import pack_message, unpack_message

__all__ = ["OwnlessUdpMulticastBus", "split_channel"]

log = logging.getLogger(__name__)

#: datagrams remembered for their loopback copy (it arrives within microseconds)
MEMORY = 1024
_PORT = re.compile(r"^\[?(?P<group>[^\]]+?)\]?:(?P<port>\d+)$")


def split_channel(channel: str) -> tuple[str, int]:
    """``"239.74.163.2:43200"`` -> ``("239.74.163.2", 43200)``; no port: python-can's."""
    m = _PORT.match(channel)
    if m is None or (":" in m.group("group") and not channel.startswith("[")):
        return channel, 43113
    return m.group("group"), int(m.group("port"))


class OwnlessUdpMulticastBus(UdpMulticastBus):
    """:class:`UdpMulticastBus` that does not receive the frames it sent."""

    def __init__(self, channel: str, **kwargs: Any) -> None:
        group, port = split_channel(channel)
        super().__init__(group, port=port, **kwargs)
        self.channel_info = f"udp_multicast {group}:{port}"
        self._sent: Counter[bytes] = Counter()
        self._order: deque[bytes] = deque()
        #: datagrams received that were no frame (dropped)
        self.malformed = 0

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if self.protocol is not can.CanProtocol.CAN_FD and msg.is_fd:
            raise can.CanOperationError("cannot send an FD frame on a bus opened without FD")
        data = pack_message(msg)
        self._sent[data] += 1
        self._order.append(data)
        if len(self._order) > MEMORY:       # a copy never received (a full socket buffer)
            self._forget(self._order.popleft())
        try:
            self._multicast.send(data, timeout)
        except BaseException:
            self._forget(data)
            raise

    def _forget(self, data: bytes) -> None:
        left = self._sent.get(data, 0) - 1
        if left > 0:
            self._sent[data] = left
        else:
            self._sent.pop(data, None)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        end = None if timeout is None else time.monotonic() + timeout
        while True:
            left = None if end is None else max(0.0, end - time.monotonic())
            result = self._multicast.recv(left)
            if not result:
                return None, False
            data, _, stamp = result
            if data in self._sent:
                # our own, looped back by the host; read on (a poll too: returning None
                # here would tell a real-time reader the queue is empty while it is not)
                self._forget(data)
                continue
            try:
                msg = unpack_message(data, replace={"timestamp": stamp}, check=True)
            except Exception as exc:  # noqa: BLE001 - msgpack's and Message's own errors
                self.malformed += 1
                if self.malformed == 1:
                    log.warning("%s: dropped a datagram that is no CAN frame (%d bytes: "
                                "%s); further ones are only counted", self.channel_info,
                                len(data), exc)
                continue
            if self.protocol is not can.CanProtocol.CAN_FD and msg.is_fd:
                continue
            # the filters here, not in BusABC.recv: a poll there gives up at the first
            # frame filtered out, though more may be queued behind it
            if not self._matches_filters(msg):
                continue
            return msg, True
