"""How a real-time node reads the bus between two of its ticks, late or not.

Both bus processes, the controller (``firmware-py run --realtime``) and the robot
emulator (``hil-bench emulate --realtime``), tick on absolute deadlines and block in
``bus.recv`` until the next one (that is their sleep). :func:`receive_until` is that
wait. Behind its deadline (a tick longer than the period: a slow or loaded computer, a
software-emulated guest) a node still reads the frames already queued, without
waiting (``recv(timeout=0)``), up to ``late_reads`` per tick: so a node that never
keeps up still hears every frame in order (an arm command, a torque command, a
sensor frame), and a flood of frames cannot keep it from ticking. A node that skipped
the read whenever it was late stayed deaf to the other side for as long as it stayed
late.

A bus error raised by ``recv`` propagates to the caller (each node has its own
policy: the controller faults to zero torque and keeps ticking); the frames read
before it have been handled.

Standard library and python-can only.
"""

from __future__ import annotations

from collections.abc import Callable

import can

__all__ = ["LATE_READS", "receive_until"]

#: frames read per tick, without waiting, once the deadline has passed
LATE_READS = 64

#: a deadline this close (1 us) counts as reached
_EARLY_S = 1e-6


def receive_until(bus: can.BusABC, deadline: float, now: Callable[[], float],
                  handle: Callable[[can.Message, float], object], *,
                  listener: can.Listener | None = None,
                  late_reads: int = LATE_READS) -> int:
    """Read ``bus`` until ``deadline`` (in the time of ``now()``), then at most
    ``late_reads`` frames already queued; return how many frames were read after the
    deadline.

    Every frame goes to ``listener`` (a recorder) first, then to
    ``handle(msg, now())``, in the order the bus delivers them, marked received
    (``is_rx``). A listener with ``mark()`` and ``drained(mark)``
    (:class:`can_protocol.timebase.WallClockRecording`) is told each time a ``recv``
    found the queue empty, with the mark taken before that call: the watermark up to
    which its buffered own frames can be written in order.
    """
    late = 0
    mark = getattr(listener, "mark", None)
    drained = getattr(listener, "drained", None)
    if mark is None or drained is None:
        mark = drained = None
    m = 0.0
    while True:
        remaining = deadline - now()
        if remaining <= _EARLY_S:
            if late >= late_reads:
                return late
            late += 1
            remaining = 0.0
        if mark is not None:
            m = mark()
        msg = bus.recv(timeout=remaining)
        if msg is None:
            if drained is not None:
                drained(m)
            if remaining == 0.0:
                return late - 1     # the last try found the queue empty
            continue
        # a frame read here was received by this node, whoever made it: python-can's
        # socketcan marks every frame created on this host (MSG_DONTROUTE) not-rx, so a
        # second process on the same computer (the emulator on vcan, a localizer or a
        # console on the robot) would pass for our own frames, and a recorder would
        # restamp and write them as sent
        msg.is_rx = True
        if listener is not None:
            listener.on_message_received(msg)
        handle(msg, now())
