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

import errno
import queue
import time
from typing import Any

import can
from can.bus import LOG as _LOG
from can.interfaces.virtual import VirtualBus

__all__ = ["INTERFACES", "BusSpecError", "BusUnavailable", "make_bus", "add_bus_arguments",
           "socketcan_hint"]

INTERFACES: tuple[str, ...] = ("virtual", "socketcan", "udp_multicast")
_Message = can.Message
_new_message = can.Message.__new__


def _copy(msg: can.Message, timestamp: float, channel: Any, is_rx: bool) -> can.Message:
    """What ``Message.__deepcopy__`` builds, with the stamp and channel of
    ``VirtualBus.send``: the fields stored straight into the slots (the constructor's
    argument handling was most of a frame's copy) and a fresh payload."""
    m = _new_message(_Message)
    m.timestamp = timestamp
    m.arbitration_id = msg.arbitration_id
    m.is_extended_id = msg.is_extended_id
    m.is_remote_frame = remote = msg.is_remote_frame
    m.is_error_frame = msg.is_error_frame
    m.channel = channel
    m.is_fd = msg.is_fd
    m.is_rx = is_rx
    m.bitrate_switch = msg.bitrate_switch
    m.error_state_indicator = msg.error_state_indicator
    # (the constructor gives a remote frame an empty payload)
    m.data = bytearray() if remote else bytearray(msg.data)
    m.dlc = msg.dlc
    return m


class BusSpecError(ValueError):
    """An unknown interface or a missing channel."""


class BusUnavailable(OSError):
    """The interface cannot be opened here; the message says why and what to do."""


def socketcan_hint(exc: OSError, channel: str) -> str:
    """One line for an ``OSError`` of opening SocketCAN channel ``channel``: what is
    missing (the kernel's CAN support, the interface) and how to get it."""
    vcan = (f"'sudo ip link add dev {channel} type vcan && sudo ip link set up {channel}'")
    if exc.errno in (errno.EAFNOSUPPORT, errno.EPROTONOSUPPORT):
        return (f"socketcan channel {channel!r}: this kernel has no SocketCAN ({exc.strerror}); "
                f"load it with 'sudo modprobe can_raw vcan' and create the channel with "
                f"{vcan}, or run the command inside the bench's VM: 'hil-bench vm run -- ...'")
    if exc.errno == errno.ENODEV:
        return (f"socketcan channel {channel!r}: no such CAN interface (see 'ip link'); "
                f"a virtual one: {vcan}")
    if exc.errno == errno.ENETDOWN:
        return f"socketcan channel {channel!r}: the interface is down ('sudo ip link set up " \
               f"{channel}')"
    return f"socketcan channel {channel!r}: {exc}"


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
            msg_copy = _copy(msg, timestamp, self.channel_id, bus_queue is not own)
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

    def send_all(self, msgs: list[can.Message]) -> None:
        """``send(msg)`` for each of ``msgs`` in order, each receiving queue taken once
        for all of them (what the receivers get is the same; bounded queues and wall-clock
        stamps take the frame-by-frame path)."""
        self._check_if_open()
        own = self.queue
        if not self.preserve_timestamps or any(q.maxsize > 0 for q in self.channel):
            for msg in msgs:
                self.send(msg)
            return
        channel_id = self.channel_id
        for bus_queue in self.channel:
            if bus_queue is own and not self.receive_own_messages:
                continue
            rx = bus_queue is not own
            copies = [_copy(msg, msg.timestamp, channel_id, rx) for msg in msgs]
            with bus_queue.mutex:
                bus_queue.queue.extend(copies)
                bus_queue.unfinished_tasks += len(copies)
                not_empty = bus_queue.not_empty
                if not_empty._waiters:
                    not_empty.notify(len(copies))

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
            # wakes a bounded queue's blocked senders; _waiters is read under the mutex,
            # which a waiter holds while it registers (an unbounded queue has none)
            if items and q.not_full._waiters:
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
            not_full = q.not_full
            if not_full._waiters:               # a bounded queue's blocked sender
                not_full.notify()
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
    try:
        return can.Bus(interface=interface, channel=channel, ignore_config=True,
                       receive_own_messages=receive_own_messages, can_filters=can_filters,
                       **kwargs)
    except OSError as exc:
        if interface != "socketcan":
            raise
        err = BusUnavailable(socketcan_hint(exc, channel))
        err.errno = exc.errno
        raise err from None


def add_bus_arguments(parser: Any, default_interface: str = "socketcan",
                      default_channel: str = "can0") -> None:
    """Add ``--interface`` and ``--channel`` to an argparse parser."""
    parser.add_argument("--interface", choices=INTERFACES, default=default_interface,
                        help=f"python-can interface (default {default_interface})")
    parser.add_argument("--channel", default=default_channel,
                        help=f"bus channel (default {default_channel})")
