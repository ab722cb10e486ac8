"""Bench side of the lock-step protocol, and the emulator's two shells on a bus.

Step k (virtual time ``t_k = k T``): the bench integrates the plant to ``t_k``, sends the
sensor frames due, the operator's frames, then the step frame (k, t_k); it takes every
frame that arrives until the controller's step-done k at ``t_k`` (torque commands,
zero-order hold over ``[t_k, t_k+1)``) and moves on. A controller that does not answer
within ``timeout_s`` of wall time is reported and the bench runs on without it, so the
drives' command watchdog sees virtual time pass and zeroes the torque.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

import can

from can_protocol.collector import RealtimeCollector
from can_protocol.rxwait import receive_until
from hil_bench.emulator.core import EmulatorCore

__all__ = ["LockstepBench", "run_emulator_lockstep", "run_emulator_realtime"]

log = logging.getLogger(__name__)


class LockstepBench:
    """Per-step logic of the bench, independent of how frames travel."""

    def __init__(self, emu: EmulatorCore) -> None:
        self.emu = emu
        self.k = -1
        self.t_k = 0.0
        self.unanswered = 0

    def begin(self, k: int) -> list[can.Message]:
        """Frames that open step ``k``: sensors and status due, operator, step frame."""
        self.k = k
        self.t_k = k * self.emu.period_s
        self.emu.step_done = None
        emu = self.emu
        frames = emu.advance(self.t_k)
        frames += emu.operator_frames(self.t_k)
        frames.append(emu.step_frame(k, self.t_k))
        return emu.outgoing(frames, self.t_k)

    def receive(self, msg: can.Message) -> bool:
        """Take one frame during step k; True once step-done k has arrived."""
        self.emu.handle(msg, self.t_k)
        return self.emu.step_done == (self.k & 0xFFFF)


def send_frames(bus: can.BusABC, frames: list[can.Message],
                listener: can.Listener | None) -> None:
    """Send ``frames`` in order; one that fails is logged and skipped (the rest still go
    out); each sent one is recorded to ``listener`` as this process's own."""
    for frame in frames:
        try:
            bus.send(frame)
        except (can.CanError, OSError) as exc:
            log.warning("emulator send failed: %s", exc)
            continue
        if listener is not None:
            frame.is_rx = False
            listener.on_message_received(frame)


def run_emulator_lockstep(emu: EmulatorCore, bus: can.BusABC, duration_s: float, *,
                          max_preroll_s: float = 10.0, timeout_s: float = 2.0,
                          startup_timeout_s: float = 60.0,
                          listener: can.Listener | None = None,
                          stop: threading.Event | None = None,
                          on_step: Callable[[LockstepBench], None] | None = None) -> int:
    """Run lock-step steps on ``bus`` until ``duration_s`` of plant time after the robot
    was released (or ``max_preroll_s`` of virtual time without a release); return how
    many steps went unanswered. Step 0 waits (up to ``startup_timeout_s``) for the
    controller's first status frame, so the two processes may start in either order."""
    bench = LockstepBench(emu)
    start = time.monotonic()
    while emu.controller_state is None and time.monotonic() - start < startup_timeout_s:
        if stop is not None and stop.is_set():
            return 0
        msg = bus.recv(timeout=0.2)     # the controller's status says it is listening
        if msg is not None:
            emu.handle(msg, 0.0)
    if emu.controller_state is None:
        log.warning("lock-step: no controller status within %.0f s; starting anyway",
                    startup_timeout_s)
    k = 0
    while stop is None or not stop.is_set():
        if emu.t_release is None and k * emu.period_s > max_preroll_s:
            log.warning("lock-step: the drives were never armed within %.1f s", max_preroll_s)
            break
        if emu.t_release is not None and emu.plant_time >= duration_s - 1e-9:
            break
        send_frames(bus, bench.begin(k), listener)
        deadline = time.monotonic() + timeout_s
        done = False
        while not done:
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                break
            msg = bus.recv(timeout=remaining)
            if msg is None:
                continue
            if listener is not None:
                listener.on_message_received(msg)
            done = bench.receive(msg)
        if not done:
            bench.unanswered += 1
            if bench.unanswered == 1:
                log.warning("lock-step: no step-done for step %d within %.1f s; running on",
                            k, timeout_s)
            timeout_s = min(timeout_s, 0.05)
        if on_step is not None:
            on_step(bench)
        k += 1
    return bench.unanswered


def run_emulator_realtime(emu: EmulatorCore, bus: can.BusABC, duration_s: float, *,
                          tick_s: float = 5e-4, stop: threading.Event | None = None,
                          listener: can.Listener | None = None,
                          clock: Callable[[], float] = time.monotonic,
                          on_tick: Callable[[EmulatorCore, float], None] | None = None,
                          collector: RealtimeCollector | None = None) -> None:
    """Run the emulator on the wall clock: frames in as they come, plant advanced and
    frames out every ``tick_s`` on absolute deadlines.

    ``collector`` (frozen by the caller) runs its due pass after each tick's frames are
    sent; once the robot is released (its plant driven) only young passes.
    """
    origin = clock()

    def since() -> float:
        return clock() - origin

    k = 0
    while True:
        if stop is not None and stop.is_set():
            break
        deadline = k * tick_s
        if deadline > duration_s:
            break
        # behind the deadline the frames already queued are still read, bounded, so that
        # an emulator that never keeps up still hears the controller (can_protocol.rxwait)
        receive_until(bus, deadline, since, emu.handle, listener=listener)
        now = clock() - origin
        send_frames(bus, emu.outgoing(emu.advance(now) + emu.operator_frames(now), now),
                    listener)
        if on_tick is not None:
            on_tick(emu, now)
        if collector is not None:
            collector.after_tick(emu.t_release is not None)
        k = max(k + 1, int(now / tick_s) + 1)
