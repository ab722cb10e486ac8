"""The controller process: config + bus + optional recorder -> the right shell.

Used by ``firmware-py run``. SIGTERM/SIGINT stop the loop; on the way out the drives get
zero torque and a disarm, and the recorder is closed.
"""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path

import can

from can_protocol.collector import collector_for
from can_protocol.hardening import hardened
from can_protocol.shell import process_shell
from can_protocol.timebase import WallClockRecording
from firmware_py.config.controller import ControllerConfig
from firmware_py.config.runtime import RuntimeConfig
from firmware_py.kernel_cache import current as kernel_cache
from firmware_py.runtime.core import ControllerCore
from firmware_py.runtime.lockstep import run_lockstep
from firmware_py.runtime.loop import run_realtime, send_frames
from firmware_py.runtime.startup import build_timed

__all__ = ["drain_backlog", "run_controller"]

log = logging.getLogger(__name__)


def drain_backlog(bus: can.BusABC, listener: can.Listener | None,
                  limit_s: float = 0.5) -> int:
    """Read (and record) the frames queued on ``bus`` while the core was built; return
    how many.

    They are not handed to the core: the real-time loop stamps a frame with the time it
    reads it, so a sensor frame queued during a start-up of seconds would pass for a
    fresh one. Stops after ``limit_s`` on a bus that never goes quiet.
    """
    n = 0
    end = time.monotonic() + limit_s
    while time.monotonic() < end:
        msg = bus.recv(timeout=0.0)
        if msg is None:
            break
        n += 1
        msg.is_rx = True    # received, whichever host made it (can_protocol.rxwait)
        if listener is not None:
            listener.on_message_received(msg)
    return n


def run_controller(config: ControllerConfig, bus: can.BusABC, *, lockstep: bool | None = None,
                   record: str | Path | None = None, duration_s: float | None = None,
                   max_steps: int | None = None, idle_timeout_s: float = 10.0,
                   stop: threading.Event | None = None,
                   record_max_bytes: int | None = None,
                   startup_timeout_s: float | None = 60.0) -> ControllerCore:
    """Run the controller on ``bus`` until stopped; return the core (for its final state).

    lockstep : None = ``[runtime] timing``; record : trace file (suffix picks the format);
    record_max_bytes : rotate the recording at this size (None = one file); duration_s :
    real-time mode stops after this long; max_steps / idle_timeout_s : lock-step mode
    stops after this many steps / this long without a frame (``startup_timeout_s`` before
    the first frame).
    """
    rt = config.runtime or RuntimeConfig()
    use_lockstep = rt.timing == "lockstep" if lockstep is None else lockstep
    core, startup = build_timed(config)
    cache = kernel_cache()
    log.info("controller: %s; kernel cache %s", startup.summary(),
             "none" if cache is None else cache.error or cache.path)
    with process_shell(record, stop, max_bytes=record_max_bytes) as (stop, recorder):
        # real time: both directions on the wall clock (can_protocol.timebase); lock-step
        # keeps the virtual time of its frames, so that its trace is deterministic
        sink = recorder if recorder is None or use_lockstep else WallClockRecording(recorder)
        try:
            if use_lockstep:
                log.info("controller: lock-step on %s", bus.channel_info)
                steps = run_lockstep(core, bus, max_steps=max_steps, idle_timeout_s=idle_timeout_s,
                                     listener=sink, stop=stop,
                                     startup_timeout_s=startup_timeout_s)
                log.info("controller: %d steps, state %s, fault %s", steps, core.state,
                         core.fault_reason)
            else:
                stale = drain_backlog(bus, sink)
                if stale:
                    log.info("controller: %d frames queued while starting, recorded, not "
                             "handled", stale)
                # the thread is put back as it was when the loop returns: run in-process
                # (a test, the in-process demo), a policy left behind would be inherited
                # by every process this one starts afterwards
                with hardened(rt.sched_fifo_priority, rt.mlockall,
                              rt.cpu_affinity) as applied:
                    log.info("controller: real time at %.0f Hz on %s (hardening: %s)", rt.rate_hz,
                             bus.channel_info, ", ".join(applied) or "none")
                    # after start-up, warm-up and mlockall: what is alive now is never walked
                    # again (can_protocol.collector)
                    collector = collector_for(rt.collector, rt.gc_young_limit)
                    if collector is not None:
                        log.info("controller: collector frozen (%d objects), automatic passes "
                                 "off", collector.freeze())
                    try:
                        stats = run_realtime(core, bus, core.dt, duration_s=duration_s,
                                             stop=stop, listener=sink, collector=collector)
                    finally:
                        if collector is not None:
                            collector.release()
                    log.info("controller: %d ticks, jitter p50/p99/max %.0f/%.0f/%.0f us, compute "
                             "p50/p99/max %.0f/%.0f/%.0f us, cpu per period p50/mean %.0f/%.0f "
                             "us, overruns %d, pauses %d (max %.1f ms), collector passes %s "
                             "(while running %d, max %.0f us)", stats.ticks,
                             stats.jitter_p50_us, stats.jitter_p99_us, stats.jitter_max_us,
                             stats.compute_p50_us, stats.compute_p99_us, stats.compute_max_us,
                             stats.cpu_p50_us, stats.cpu_mean_us,
                             stats.overruns, stats.pauses, stats.pause_max_us / 1e3,
                             "/".join(map(str, stats.gc_passes)), stats.gc_running_passes,
                             stats.gc_running_pause_max_us)
        finally:
            now = core.law_time
            send_frames(core, bus, core.shutdown_frames(now), now, sink)
            malformed = getattr(bus, "malformed", 0)     # udp_multicast: stray datagrams
            if malformed:
                log.warning("controller: %d datagrams on %s were no CAN frame (dropped)",
                            malformed, bus.channel_info)
            if isinstance(sink, WallClockRecording):
                sink.flush()
                log.info("controller: %s", sink.summary())
    return core
