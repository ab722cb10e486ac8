"""The bus factory of the project's command-line tools (the controller's and the bench's).

``virtual`` and ``socketcan``: one process on python-can's in-process virtual bus,
or a kernel CAN interface (``vcan0`` in tests, ``can0`` on the robot); and
``udp_multicast``, several processes on a computer without vcan
(:mod:`firmware_py.runtime.udpbus`, channel ``GROUP[:PORT]``).
``ignore_config=True`` always, so ``~/can.conf`` and ``CAN_*`` environment variables
never change a run behind its back. ``hil_bench.buses`` re-exports it for the bench.

``virtual`` is python-can's :class:`can.interfaces.virtual.VirtualBus` with one change:
a sent frame is copied for each receiver by the :class:`can.Message` constructor instead
of :func:`copy.deepcopy` (the same fields and a fresh payload; deepcopy was the largest
cost of a lock-step HIL step), a poll (``recv(timeout=0)``) takes the queue without
reading the clock, ``drain()`` takes every queued frame at once, and a send notifies the
receiving queue only when a thread waits on it (``Condition._waiters``, read under the
queue's mutex, which a waiter holds while it registers). With no filters and no receive
logging these skip python-can's per-frame bookkeeping; frames are unchanged.
"""

from __future__ import annotations

import queue
import time
from typing import Any

import can
from can.bus import LOG as _LOG
from can.interfaces.virtual import VirtualBus

__all__ = ["INTERFACES", "BusSpecError", "make_bus", "add_bus_arguments"]

INTERFACES: tuple[str, ...] = ("virtual", "socketcan", "udp_multicast")
_Message = can.Message


class BusSpecError(ValueError):
    """An unknown interface or a missing channel."""


class _VirtualBus(VirtualBus):
    """:class:`VirtualBus` delivering the same frames as python-can's, copied cheaply."""

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self._check_if_open()
        timestamp = msg.timestamp if self.preserve_timestamps else time.time()
        all_sent = True
        own = self.queue
        for bus_queue in self.channel:
            if bus_queue is own and not self.receive_own_messages:
                continue
            # what Message.__deepcopy__ builds, with the channel of VirtualBus.send
            # (positional: Message's keyword handling was a third of a frame's cost)
            msg_copy = _Message(
                timestamp, msg.arbitration_id, msg.is_extended_id, msg.is_remote_frame,
                msg.is_error_frame, self.channel_id, msg.dlc, bytearray(msg.data), msg.is_fd,
                bus_queue is not own, msg.bitrate_switch, msg.error_state_indicator)
            if bus_queue.maxsize <= 0:
                # an unbounded queue never blocks: Queue.put without its not_full wait
                with bus_queue.mutex:
                    bus_queue.queue.append(msg_copy)
                    bus_queue.unfinished_tasks += 1
                    # wakes a blocked recv (real-time mode); in lock-step nobody waits,
                    # and Condition.notify's ownership check costs more than the append
                    not_empty = bus_queue.not_empty
                    if not_empty._waiters:
                        not_empty.notify()
                continue
            try:
                bus_queue.put(msg_copy, block=True, timeout=timeout)
            except queue.Full:
                all_sent = False
        if not all_sent:
            raise can.CanOperationError("Could not send message to one or more recipients")

    def recv(self, timeout: float | None = None) -> can.Message | None:
        if timeout != 0.0 or self._filters is not None or _LOG.isEnabledFor(
                self.RECV_LOGGING_LEVEL):
            return super().recv(timeout)
        # a poll with no filters and no receive logging: what BusABC.recv does, directly
        return self._recv_internal(0.0)[0]

    def drain(self) -> list[can.Message]:
        """Every queued frame, oldest first: what ``recv(timeout=0)`` returns until None."""
        if self._filters is not None or _LOG.isEnabledFor(self.RECV_LOGGING_LEVEL):
            out = []
            while (msg := self.recv(timeout=0.0)) is not None:
                out.append(msg)
            return out
        self._check_if_open()
        q = self.queue
        with q.mutex:
            items = list(q.queue)
            q.queue.clear()
            if items:
                q.not_full.notify(len(items))
        return items

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if timeout != 0.0:
            return super()._recv_internal(timeout)
        # a poll (lock-step drains the queue): what get(timeout=0) does, without its clock
        self._check_if_open()
        q = self.queue
        # Queue.get(block=False) without its condition-variable round trip
        with q.mutex:
            if not q.queue:
                return None, False
            msg = q.queue.popleft()
            q.not_full.notify()                 # wakes a bounded queue's blocked sender
        return msg, False


def make_bus(interface: str, channel: str, *, receive_own_messages: bool = False,
             can_filters: list[dict[str, int]] | None = None, fd: bool = False,
             **kwargs: Any) -> can.BusABC:
    """Open a bus.

    Parameters
    ----------
    interface : ``"virtual"``, ``"socketcan"`` or ``"udp_multicast"``.
    channel : virtual channel name or kernel interface (``"vcan0"``, ``"can0"``).
    receive_own_messages : deliver this bus's own sends back to it.
    can_filters : python-can filter dicts (``can_id``, ``can_mask``); on socketcan they
        are installed in the kernel.
    fd : open the interface CAN FD capable (socketcan: FD frames are sent and received
        only then; the virtual bus carries them always).
    kwargs : passed to the interface (e.g. ``preserve_timestamps`` for ``virtual``).
    """
    if interface not in INTERFACES:
        raise BusSpecError(f"interface {interface!r} is not one of {list(INTERFACES)}")
    if not channel:
        raise BusSpecError("a channel is required (e.g. vcan0, can0, or a virtual channel name)")
    if interface == "virtual":
        # what can.Bus(interface="virtual", ignore_config=True) constructs, cheaper sends
        return _VirtualBus(channel, receive_own_messages=receive_own_messages,
                           can_filters=can_filters, **kwargs)
    kwargs.pop("preserve_timestamps", None)
    if interface == "udp_multicast":
        from firmware_py.runtime.udpbus import OwnlessUdpMulticastBus
        return OwnlessUdpMulticastBus(channel, fd=fd, can_filters=can_filters,
                                      receive_own_messages=receive_own_messages, **kwargs)
    if fd:
        kwargs["fd"] = True
    return can.Bus(interface=interface, channel=channel, ignore_config=True,
                   receive_own_messages=receive_own_messages, can_filters=can_filters, **kwargs)


def add_bus_arguments(parser: Any, default_interface: str = "socketcan",
                      default_channel: str = "can0") -> None:
    """Add ``--interface`` and ``--channel`` to an argparse parser."""
    parser.add_argument("--interface", choices=INTERFACES, default=default_interface,
                        help=f"python-can interface (default {default_interface})")
    parser.add_argument("--channel", default=default_channel,
                        help=f"bus channel (default {default_channel})")
