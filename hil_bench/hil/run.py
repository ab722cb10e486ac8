"""Controller and emulator in one process on python-can's virtual bus.

Lock-step (default): one thread drives both cores step by step through two virtual bus
instances on one channel, with exactly the frames and the order of the two-process run
(``firmware-py run --lockstep`` + ``hil-bench emulate --lockstep``), so the torque
frames are the same bit for bit. Real time: the controller's fixed-rate loop and the
emulator's wall-clock loop in two threads.
"""

from __future__ import annotations

import logging
import sys
import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import can
import numpy as np

import can_protocol as cp
from can_protocol.collector import collector_for
from can_protocol.hardening import hardened
from can_protocol.timebase import WallClockRecording
from firmware_py.config.auth import AuthConfig
from firmware_py.runtime.core import ControllerCore
from firmware_py.runtime.lockstep import LockstepServer
from firmware_py.runtime.loop import run_realtime, send_frames
from hil_bench.buses import make_bus
from hil_bench.emulator.config import FaultsConfig
from hil_bench.emulator.core import EmulatorCore
from hil_bench.emulator.factory import make_emulator
from hil_bench.emulator.lockstep import LockstepBench, run_emulator_realtime
from hil_bench.hil.auth import hil_auth
from hil_bench.hil.setup import initial_state
from hil_bench.scenario import Scenario

log = logging.getLogger(__name__)

__all__ = ["HilResult", "run_hil", "torque_frames"]


@dataclass
class HilResult:
    """A HIL run, sampled once per control period after the robot was released.

    t : (n,) plant time [s]; y : (n, 13) true plant state; ref : (n, 5) reference x_r at
    the controller's law time; meas : (n, 12) the controller's measured state (estimate);
    tau_cmd : (n, 2) commanded torque [N m]; tau_applied : (n, 2) drive output [N m];
    states : controller state per sample; final_state, fault_reason : at the end;
    steps : control periods run; wall_s : wall time; frames : every frame on the bus
    (when kept); emulator : the emulator core at the end (its drives' state).
    """

    t: np.ndarray
    y: np.ndarray
    ref: np.ndarray
    meas: np.ndarray
    tau_cmd: np.ndarray
    tau_applied: np.ndarray
    states: list[str]
    final_state: str
    fault_reason: str | None
    steps: int
    wall_s: float
    mode: str
    frames: list[can.Message] = field(default_factory=list)
    watchdog: list[tuple[float, float | None]] = field(default_factory=list)
    loop: Any = None
    step_wall_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    parts_s: dict[str, float] = field(default_factory=dict)
    cpu_s: float = 0.0
    emulator: Any = None
    fixes: list[tuple[float, float, float, bool]] = field(default_factory=list)
    fix_status: Any = None
    t_release: float = 0.0
    #: authenticated bus: received frames per outcome (``AuthStatus`` value) at the
    #: controller and at the bench, and the bench's stops (empty when off)
    auth: dict[str, Any] = field(default_factory=dict)

    @property
    def pos_err(self) -> np.ndarray:
        """|(u_b, v_b)_ref - (u_b, v_b)_true| (n,) [m]."""
        return np.hypot(self.ref[:, 0] - self.y[:, 0], self.ref[:, 1] - self.y[:, 1])

    @property
    def realtime_factor(self) -> float:
        """Simulated control time per wall second."""
        return (self.t[-1] if self.t.size else 0.0) / max(self.wall_s, 1e-9)

    @property
    def realtime_factor_cpu(self) -> float:
        """Simulated control time per second of this process's CPU time (what the run would
        reach on an otherwise idle core)."""
        return (self.t[-1] if self.t.size else 0.0) / max(self.cpu_s, 1e-9)


class _Sampler:
    def __init__(self) -> None:
        self.rows: list[tuple] = []
        self.step_wall: list[float] = []
        self.parts = {"emulator_s": 0.0, "controller_s": 0.0, "bus_and_glue_s": 0.0}

    def add(self, ctrl: ControllerCore, emu: EmulatorCore) -> None:
        if emu.t_release is None:
            return
        # a reference that is a pure function of time is evaluated once at the end, in
        # result(); a live one (operator setpoints) changes as frames arrive: read it now
        t = emu.plant_time
        ref = None
        if getattr(ctrl.law, "setpoints", None) is not None:
            ref = np.asarray(ctrl.law.reference.at(max(t, 0.0)))[:5]
        # the drives' torques as a list (emu.applied_torque's values; one array for all
        # rows is built in result())
        self.rows.append((t, emu.true_state, ref, ctrl.meas.copy(), ctrl.tau.copy(),
                          [d.applied() for d in emu.drives.models], ctrl.state))

    def result(self, ctrl: ControllerCore, steps: int, wall: float, mode: str,
               frames: list[can.Message]) -> HilResult:
        at = ctrl.law.reference.at
        self.rows = [(r[0], r[1], np.asarray(at(max(r[0], 0.0)))[:5] if r[2] is None else r[2],
                      *r[3:]) for r in self.rows]

        def col(i: int, width: int) -> np.ndarray:
            if not self.rows:
                return np.zeros((0, width)) if width else np.zeros(0)
            return np.array([r[i] for r in self.rows])

        return HilResult(t=col(0, 0), y=col(1, 13), ref=col(2, 5), meas=col(3, 12),
                         tau_cmd=col(4, 2), tau_applied=col(5, 2),
                         states=[r[6] for r in self.rows], final_state=ctrl.state,
                         fault_reason=ctrl.fault_reason, steps=steps, wall_s=wall, mode=mode,
                         frames=frames)


def torque_frames(frames: list[can.Message]) -> list[tuple[int, bytes]]:
    """(arbitration id, payload) of every torque command, in bus order."""
    cfg = cp.BusConfig()
    ids = {cp.frame_id(cfg, cp.Function.TORQUE_CMD, n) for n in cfg.motors}
    return [(m.arbitration_id, bytes(m.data)) for m in frames if m.arbitration_id in ids]


def _drainer(bus: can.BusABC) -> Callable[[], list[can.Message]]:
    """A call that takes every queued frame of ``bus``: its ``drain`` (the project's
    virtual bus) or polls until empty."""
    drain = getattr(bus, "drain", None)
    if drain is not None:
        return drain

    def poll() -> list[can.Message]:
        out = []
        while (msg := bus.recv(timeout=0.0)) is not None:
            out.append(msg)
        return out

    return poll


def run_hil(scenario: Scenario, *, duration_s: float | None = None, noise: bool = True,
            seed: int = 1, faults: FaultsConfig | None = None, realtime: bool = False,
            listener: can.Listener | None = None, keep_frames: bool = False,
            channel: str | None = None, controller_config: Any = None,
            kill_controller_at: float | None = None,
            operator: Callable[[float], list[can.Message]] | None = None,
            auth: AuthConfig | None = None,
            inject: Callable[[float], list[can.Message]] | None = None) -> HilResult:
    """Run the scenario closed loop over CAN for ``duration_s`` of plant time.

    noise : emulator sensor noise/bias; faults : overrides ``[faults]``; listener : gets
    every frame (a recorder); keep_frames : keep them in the result; controller_config :
    override the controller's view (e.g. another gain); kill_controller_at : plant time
    at which the controller stops (it sends nothing more), to exercise the drives'
    watchdog; operator : ``operator(plant_time) -> frames`` sent with each step's sensor
    frames once the robot is released (lock-step only; hil_bench.hil.operator).
    """
    if (operator is not None or inject is not None) and realtime:
        raise ValueError("a scripted operator or forger runs in lock-step only")
    T = duration_s if duration_s is not None else scenario.scenario.duration_s
    secured = hil_auth(auth if auth is not None else getattr(scenario, "auth", None))
    bus_cfg = getattr(scenario, "bus", None) or cp.BusConfig()
    ctrl = ControllerCore(controller_config or scenario.controller,
                          auth=secured.controller(bus_cfg) if secured else None)
    emu = make_emulator(scenario, y0=initial_state(scenario, ctrl.law), noise=noise, seed=seed,
                       faults=faults, auth=secured.bench(bus_cfg) if secured else None)
    chan = channel or f"hil-{uuid.uuid4().hex[:8]}"
    frames: list[can.Message] = []

    def tap(msg: can.Message) -> None:
        if keep_frames:
            frames.append(msg)
        if listener is not None:
            listener.on_message_received(msg)

    # lock-step frames keep their virtual-time stamps, so the trace is reproducible too
    ctrl_bus = make_bus("virtual", chan, preserve_timestamps=not realtime)
    emu_bus = make_bus("virtual", chan, preserve_timestamps=not realtime)
    sampler = _Sampler()
    wall0 = time.perf_counter()
    cpu0 = time.process_time()
    try:
        if realtime:
            steps = _realtime(ctrl, emu, ctrl_bus, emu_bus, T, sampler, tap, kill_controller_at)
        else:
            # no tap at all when nobody listens: two calls per frame saved
            steps = _lockstep(ctrl, emu, ctrl_bus, emu_bus, T, sampler,
                              tap if keep_frames or listener is not None else None,
                              kill_controller_at, operator, inject)
    finally:
        ctrl_bus.shutdown()
        emu_bus.shutdown()
    wall = time.perf_counter() - wall0
    cpu = time.process_time() - cpu0
    res = sampler.result(ctrl, steps, wall, "realtime" if realtime else "lockstep", frames)
    res.watchdog = [(d.last_command, d.tripped_at) for d in emu.drives.models]
    res.loop = ctrl.loop
    res.step_wall_s = np.array(sampler.step_wall)
    res.parts_s = dict(sampler.parts)
    res.cpu_s = cpu
    res.emulator = emu
    # the localizer's fix stream and the fusion's counters ([localizer_sim], [localizer])
    res.fixes = emu.fix_log
    res.t_release = emu.t_release or 0.0
    status = getattr(ctrl.estimator, "fix_status", None)
    res.fix_status = status() if status is not None else None
    if ctrl.auth is not None:
        res.auth = {"controller": {k.value: v for k, v in ctrl.auth.node.counts.items()},
                    "bench": {k.value: v for k, v in emu.auth.counts.items()},
                    "bench_stops": list(emu.auth_stops),
                    "dropped_before_sync": ctrl.auth.dropped_before_sync}
    return res


def _sender(bus: can.BusABC) -> Callable[[list[can.Message]], None]:
    """A call that sends a list of frames in order: the project's virtual bus's
    ``send_all`` (each receiving queue taken once per list) or ``send`` frame by frame."""
    send_all = getattr(bus, "send_all", None)
    if send_all is not None:
        return send_all

    def send_each(msgs: list[can.Message]) -> None:
        for msg in msgs:
            bus.send(msg)

    return send_each


def _lockstep(ctrl, emu, ctrl_bus, emu_bus, T, sampler, tap, kill_at, operator=None,
              inject=None) -> int:
    server = LockstepServer(ctrl)
    bench = LockstepBench(emu)
    parts = sampler.parts
    clock = time.perf_counter
    drain_ctrl, drain_emu = _drainer(ctrl_bus), _drainer(emu_bus)
    send_emu, send_ctrl = _sender(emu_bus), _sender(ctrl_bus)
    # bench.receive(msg) is emu.handle(msg, t_k) and the step-done check, which the loop
    # does not need: it runs the step's frames to the end anyway
    feed, take = server.feed_all, emu.handle
    step_wall, add = sampler.step_wall.append, sampler.add
    t_emu_sum = t_ctrl_sum = t_glue_sum = 0.0
    k = 0
    max_steps = int(round(T / emu.period_s)) + 1000      # pre-roll until armed is short
    while k < max_steps:
        t0 = clock()
        frames = bench.begin(k)
        if operator is not None and emu.t_release is not None:
            # before the step's Step frame
            frames = emu.outgoing(operator(emu.plant_time), bench.t_k, False) + frames
        if inject is not None and emu.t_release is not None:
            frames = inject(emu.plant_time) + frames
        t1 = clock()
        send_emu(frames)
        if tap is not None:
            for frame in frames:
                tap(frame)
        alive = kill_at is None or emu.t_release is None or emu.plant_time < kill_at - 1e-12
        received = drain_ctrl()
        c0 = clock()
        # one step frame per step (the last the bench sent): the controller's answer
        out = feed(received)
        c1 = clock()
        if out and alive:
            try:
                send_ctrl(out)
            except (can.CanError, OSError):
                # frame by frame, each failure reported to the core (it faults). Nothing
                # was delivered: this run's buses are unbounded and keep the frames'
                # stamps, so send_all either queues the whole list or fails before any
                # (a closed bus)
                send_frames(ctrl, ctrl_bus, out, server.t_k)
        received = drain_emu()
        t_k = bench.t_k
        e0 = clock()
        if tap is None:
            for msg in received:
                take(msg, t_k)
        else:
            for msg in received:
                tap(msg)
                take(msg, t_k)
        t2 = clock()
        t_emu = (t1 - t0) + (t2 - e0)
        t_ctrl = c1 - c0
        wall = t2 - t0
        step_wall(wall)
        t_emu_sum += t_emu
        t_ctrl_sum += t_ctrl
        t_glue_sum += wall - t_emu - t_ctrl
        add(ctrl, emu)
        k += 1
        if emu.t_release is not None and emu.plant_time >= T - 1e-9:
            break
    parts["emulator_s"] += t_emu_sum
    parts["controller_s"] += t_ctrl_sum
    parts["bus_and_glue_s"] += t_glue_sum
    return k


def _realtime(ctrl, emu, ctrl_bus, emu_bus, T, sampler, tap, kill_at) -> int:
    stop_ctrl = threading.Event()
    stop_all = threading.Event()
    lock = threading.Lock()

    class _Tap(can.Listener):
        def on_message_received(self, msg: can.Message) -> None:
            with lock:
                tap(msg)

    # one interpreter for both: the controller's loop runs the process's collector in its
    # slack (can_protocol.collector); the emulator thread's allocations count there too
    rt = ctrl.config.runtime
    collector = collector_for(rt.collector, rt.gc_young_limit) if rt else collector_for("frozen")

    def controller() -> None:
        run_realtime(ctrl, ctrl_bus, ctrl.dt, stop=stop_ctrl, collector=collector)

    def on_tick(e: EmulatorCore, now: float) -> None:
        with lock:
            sampler.add(ctrl, e)
        if e.t_release is not None:
            if kill_at is not None and e.plant_time >= kill_at:
                stop_ctrl.set()
            if e.plant_time >= T:
                stop_all.set()

    # two threads share the GIL: hand it over every 0.2 ms instead of every 5 ms, or the
    # controller wakes up late whenever the emulator integrates
    switch = sys.getswitchinterval()
    sys.setswitchinterval(2e-4)
    # [runtime] sched_fifo_priority / mlockall / cpu_affinity as the controller process
    # applies them (docs/deploy.md), here to both threads: the emulator's thread stands for
    # the robot's sensors and must be on time as well; undone before the report is drawn
    hardening = hardened(rt.sched_fifo_priority, rt.mlockall, rt.cpu_affinity) if rt \
        else hardened()
    with hardening as applied:
        if applied:
            log.info("real-time demo: %s (controller and emulator threads)",
                     ", ".join(applied))
        # before the controller's loop starts: the freeze's one full pass holds the
        # interpreter for as long as a pass of the whole start-up heap takes
        if collector is not None:
            collector.freeze()
        th = threading.Thread(target=controller, name="controller", daemon=True)
        th.start()
        # what the emulator receives carries the bus's wall-clock stamps, what it sends its
        # loop's seconds: restamped on the wall clock, so the frames kept and the trace are
        # in one time base (as the emulator process records them, hil_bench.hil.emulate)
        tapped = WallClockRecording(_Tap())
        try:
            run_emulator_realtime(emu, emu_bus, T + 5.0, tick_s=ctrl.dt, stop=stop_all,
                                  listener=tapped, on_tick=on_tick)
        finally:
            stop_ctrl.set()
            th.join(timeout=2.0)
            sys.setswitchinterval(switch)
            if collector is not None:
                collector.release()
            tapped.flush()
    return ctrl.ticks
