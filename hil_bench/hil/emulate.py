"""The emulator process (``hil-bench emulate``): scenario + bus -> lock-step or real time.

The robot starts from the offline simulation's initial state of the scenario. SIGTERM /
SIGINT stop the run; the recorder is closed on the way out.
"""

from __future__ import annotations

import logging
import threading
from pathlib import Path

import can

import can_protocol as cp
from can_protocol.collector import collector_for
from can_protocol.hardening import hardened
from can_protocol.shell import process_shell
from can_protocol.timebase import WallClockRecording
from hil_bench.emulator.config import FaultEvent, FaultsConfig
from hil_bench.emulator.core import EmulatorCore
from hil_bench.emulator.factory import make_emulator
from hil_bench.emulator.lockstep import run_emulator_lockstep, run_emulator_realtime, send_frames
from hil_bench.hil.arming import ArmOperator
from hil_bench.hil.auth import hil_auth
from hil_bench.hil.setup import initial_state
from hil_bench.scenario import Scenario

__all__ = ["run_emulator"]

log = logging.getLogger(__name__)


def run_emulator(scenario: Scenario, bus: can.BusABC, *, lockstep: bool | None = None,
                 record: str | Path | None = None, duration_s: float | None = None,
                 extra_faults: tuple[FaultEvent, ...] = (), noise: bool = True, seed: int = 1,
                 auto_arm: bool = True, timeout_s: float = 2.0,
                 startup_timeout_s: float = 60.0,
                 stop: threading.Event | None = None,
                 record_max_bytes: int | None = None) -> EmulatorCore:
    """Emulate the scenario's robot on ``bus``; return the core (final state, counters).

    lockstep : None = ``[runtime] timing``; duration_s : plant time after release
    (default ``[scenario] duration_s``); extra_faults : added to ``[faults]``;
    startup_timeout_s : lock-step: how long step 0 waits for the controller's first status;
    real time: how long the robot waits to be released (a controller that never arms
    leaves the emulator to stop on its own, the robot never released);
    record_max_bytes : rotate the recording at this size (None = one file).
    """
    timing = scenario.runtime.timing if scenario.runtime else "realtime"
    use_lockstep = timing == "lockstep" if lockstep is None else lockstep
    base = scenario.faults or FaultsConfig()
    faults = FaultsConfig(events=base.events + tuple(extra_faults), seed=base.seed)
    # real time: the operator repeats the arm until the controller runs (hil_bench.hil.
    # arming); lock-step keeps the emulator's single arm, its traces deterministic
    secured = hil_auth(getattr(scenario, "auth", None))
    emu = make_emulator(scenario, y0=initial_state(scenario), noise=noise, seed=seed,
                       faults=faults, auto_arm=auto_arm and use_lockstep,
                       auth=secured.bench(getattr(scenario, "bus", None) or cp.BusConfig())
                       if secured else None)
    T = duration_s if duration_s is not None else scenario.scenario.duration_s
    with process_shell(record, stop, max_bytes=record_max_bytes) as (stop, recorder):
        if use_lockstep:
            unanswered = run_emulator_lockstep(emu, bus, T, timeout_s=timeout_s,
                                               startup_timeout_s=startup_timeout_s,
                                               listener=recorder, stop=stop)
            log.info("emulator: lock-step done at plant time %.3f s, %d steps unanswered",
                     emu.plant_time, unanswered)
        else:
            operator = (ArmOperator(emu.tx, emu.bus.controller, deadline_s=startup_timeout_s)
                        if auto_arm else None)

            def until(e: EmulatorCore, now: float) -> None:
                if operator is not None:
                    send_frames(bus, e.outgoing(operator.frames(e.controller_state, now), now,
                                                False), sink)
                if e.t_release is not None:
                    if e.plant_time >= T:
                        stop.set()
                elif now > startup_timeout_s:
                    log.error("emulator: the robot was not released within %.1f s (the "
                              "controller, %s, never armed it); stopping", startup_timeout_s,
                              e.controller_state.name if e.controller_state is not None
                              else "never heard")
                    stop.set()

            # both directions on the wall clock, as candump and the controller record
            sink = None if recorder is None else WallClockRecording(recorder)
            rt = scenario.runtime
            collector = collector_for(rt.collector, rt.gc_young_limit) if rt else \
                collector_for("frozen")
            if collector is not None:
                log.info("emulator: collector frozen (%d objects), automatic passes off",
                         collector.freeze())
            # the emulator stands for the robot's sensors: it runs with the real-time
            # settings the controller has ([runtime] sched_fifo_priority, mlockall,
            # cpu_affinity), or a robot on time would be judged by late sensors
            hardening = hardened(rt.sched_fifo_priority, rt.mlockall, rt.cpu_affinity) \
                if rt else hardened()
            try:
                with hardening as applied:
                    log.info("emulator: real time (hardening: %s)", ", ".join(applied) or "none")
                    # one tick per plant step, at most 2 kHz: a 500 Hz plant ticks 4 times
                    # less often than the 2 kHz default, what a slow computer can keep up with
                    run_emulator_realtime(emu, bus, duration_s=1e9, tick_s=max(emu.h, 5e-4),
                                          stop=stop, listener=sink, on_tick=until,
                                          collector=collector)
            finally:
                if collector is not None:
                    collector.release()
                    gcs = collector.stats()
                    log.info("emulator: collector passes %s, longest %.0f us, while the "
                             "robot ran %d (longest %.0f us)",
                             "/".join(map(str, gcs.passes)), max(gcs.pause_max_us),
                             sum(gcs.running_passes), gcs.running_pause_max_us)
                if sink is not None:
                    sink.flush()
                    log.info("emulator: %s", sink.summary())
            log.info("emulator: real time done at plant time %.3f s", emu.plant_time)
    return emu
