"""Lock-step shell of the controller: virtual time from the bench's step frames.

Until the first step the controller announces itself with a status frame every 0.5 s
(the bench waits for it before step 0, so either side may start first). The bench
sends the sensor frames of step k, then the step frame (k, t_k). The
controller keeps every frame received since the last step; when the step frame arrives
it hands them to the core at the step's virtual time t_k, ticks the core at t_k and
sends what it returns (torques, status, step-done k). Nothing here reads a clock, so
the same frames in give the same frames out on any bus.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Any

import can

from firmware_py.runtime.loop import bus_error_kind, send_frames

__all__ = ["LockstepServer", "run_lockstep"]

log = logging.getLogger(__name__)


class LockstepServer:
    """Per-frame logic of the controller's lock-step mode, independent of the bus.

    ``restamp``: the frames a step delivers get the step's virtual time ``t_k`` as their
    timestamp before the core takes them. On a bus whose receive stamps are the wall
    clock (vcan, udp_multicast, a virtual bus that does not keep the sender's stamps) a
    bench running faster than real time delivers frames of different steps closer in
    wall time than they are in the plant's: a drive family that reads the stamps (the
    ODrive family's duplicate-node check compares two heartbeats' stamps) would see
    5 ms heartbeats a fraction of a millisecond apart. The frames are recorded before
    they are fed, so a trace keeps its bus stamps.
    """

    def __init__(self, core: Any, *, restamp: bool = False) -> None:
        self.core = core
        self.restamp = restamp
        self._pending: list[can.Message] = []
        self.steps = 0
        self.t_k = 0.0
        # a frame with another id is no step frame: it is queued without the core's
        # step_of call (most frames of a period)
        self._step_id = getattr(core, "step_frame_id", None)
        # a core that takes a period's frames in one call (its intake's Router.handle_all)
        self._handle_all = getattr(core, "handle_all", None)
        # an authenticated core serves a step only once its intake took the step frame
        # (verified, the next of the sequence): a forged or replayed one ticks nothing
        self._strict = getattr(core, "auth", None) is not None

    def feed(self, msg: can.Message) -> list[can.Message] | None:
        """Take one received frame; on a step frame return the frames to send."""
        step_id = self._step_id
        if step_id is not None and msg.arbitration_id != step_id:
            self._pending.append(msg)
            return None
        core = self.core
        step = core.step_of(msg)
        if step is None:
            self._pending.append(msg)
            return None
        t_k = self.t_k = step[1]
        pending = self._pending
        pending.append(msg)           # the step frame last, after the step's frames
        if self.restamp:
            for m in pending:
                m.timestamp = t_k
        if self._handle_all is not None:
            self._handle_all(pending, t_k)
        else:
            handle = core.handle
            for m in pending:
                handle(m, t_k)
        pending.clear()
        if self._strict and core.pending_step is None:
            return []
        self.steps += 1
        return core.tick(t_k)

    def feed_all(self, msgs: list[can.Message]) -> list[can.Message]:
        """``feed`` each of ``msgs`` in order; the frames to send of every step frame
        among them, in order (what sending each ``feed`` answer at once would send)."""
        step_id = self._step_id
        if step_id is None:
            out: list[can.Message] = []
            for msg in msgs:
                frames = self.feed(msg)
                if frames:
                    out += frames
            return out
        pending = self._pending
        out = []
        for msg in msgs:
            if msg.arbitration_id != step_id:
                pending.append(msg)       # feed's queueing, without a call per frame
                continue
            frames = self.feed(msg)
            if frames:
                out += frames
        return out


def run_lockstep(core: Any, bus: can.BusABC, *, max_steps: int | None = None,
                 idle_timeout_s: float | None = 5.0,
                 listener: can.Listener | None = None,
                 stop: threading.Event | None = None,
                 startup_timeout_s: float | None = 60.0) -> int:
    """Serve step frames until ``max_steps`` steps or no frame for ``idle_timeout_s``
    of wall time (``None`` waits forever). Until the first frame arrives the wait is the
    longer of the two, ``startup_timeout_s`` and ``idle_timeout_s`` (the bench may still
    be starting: loading, compiling). Returns the number of steps served."""
    # the bus's receive stamps are wall-clock artefacts of the bench's pace: the core
    # takes each step's frames at the step's virtual time, stamps included
    server = LockstepServer(core, restamp=True)
    last_rx = time.monotonic()
    timeout_s = (None if idle_timeout_s is None or startup_timeout_s is None
                 else max(idle_timeout_s, startup_timeout_s))
    next_hello = 0.0
    while max_steps is None or server.steps < max_steps:
        if stop is not None and stop.is_set():
            break
        if server.steps == 0 and time.monotonic() >= next_hello:
            # until the first step: say every 0.5 s that the controller is listening
            send_frames(core, bus, core.hello_frames(0.0), 0.0, listener)
            next_hello = time.monotonic() + 0.5
        try:
            msg = bus.recv(timeout=0.5 if timeout_s is None else min(0.5, timeout_s))
        except (can.CanError, OSError) as exc:
            core.report_bus_error(bus_error_kind(exc), server.t_k)
            time.sleep(0.1)
            continue
        if msg is None:
            if timeout_s is not None and time.monotonic() - last_rx > timeout_s:
                log.warning("lock-step: no frame for %.1f s, stopping after %d steps",
                            timeout_s, server.steps)
                break
            continue
        last_rx = time.monotonic()
        timeout_s = idle_timeout_s
        if listener is not None:
            listener.on_message_received(msg)
        frames = server.feed(msg)
        if frames is not None:
            send_frames(core, bus, frames, server.t_k, listener)
    return server.steps
