"""The controller's control cycle with authentication, side by side with the cycle without
it, in one run (JSON lines).

The cycle is what the controller does per period: its receive path (with
authentication: every frame admitted by the secure node, the stream authenticators
checked), the estimator, the law, its send path (MACs, windows, authenticators). It is
measured on the frames of real runs of the demo scenario (``hil_demo.toml``, in-process
on the virtual bus, :func:`hil_bench.hil.run.run_hil`), one per variant and shell, which
record the frames each period delivered to the controller; then, per round, a fresh
controller core of each variant takes them again period by period, the variants taking
turns period by period so that a slow spell of a shared machine falls on all of them,
timed with ``perf_counter`` around each period, with the collector's passes between
periods, not in them (as the real-time loop runs them). The variants: without
authentication on classic CAN (``plain``) and on CAN FD (``plain_fd``); with it on
classic CAN (``classic``: in-frame ArmCmd, stream windows, cryptographic PDUs) and on CAN
FD (``fd``: a MAC in every frame).

Two shells take the frames:

* ``lockstep``: a lock-step run's frames (each step's, ``LockstepServer.feed_all``'s
  input, the bench's Step frame among them) into the lock-step shell's ``feed_all``: the
  core alone (its receive path, estimator, law and send path, the StepDone answer);
* ``realtime``: a real-time run's frames (what the controller's loop received between two
  ticks: the robot's streams, no Step frames) into the real-time loop's period with the
  bus's own work in it (:class:`BusShell`: each frame taken from python-can's virtual bus
  with ``recv`` and handed to ``core.handle``, the tick, each frame it returns sent with
  ``send``; what :func:`firmware_py.runtime.loop.run_realtime` does per period, without
  its waiting and its statistics). This is the control cycle a robot runs; the first
  shows the core's share of it.

Per shell and variant, over the periods after the first 100 (start-up: the freshness files'
fsync), the median over the rounds of p50, p90, p99 and the mean, and each one's ratio to
the cycle without authentication on the same bus (``against``); also the frames per
period, each core's state at the end (``running``: the law ran) and the recorded run's
``rms_e_tail`` (the outcome must not change).

Run: ``nice -n 5 python benchmarks/bench_auth_cycle.py [--rounds 5] [--seconds 4]``
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import gc
import json
import statistics
import tempfile
import time
from pathlib import Path

import can
import numpy as np

import can_protocol as cp
import firmware_py.runtime.loop as loop_module
from can_protocol.secoc import load_key_file
from can_protocol.secoc.node import SecureNode
from firmware_py.runtime.core import ControllerCore
from firmware_py.runtime.lockstep import LockstepServer
from hil_bench.hil.auth import throwaway_auth
from hil_bench.hil.run import run_hil
from hil_bench.hil.setup import default_scenario

VARIANTS = ("plain", "classic", "plain_fd", "fd")
#: the lock-step shell's period (the core alone) and the real-time loop's (with the bus)
SHELLS = ("lockstep", "realtime")
#: each variant's cycle is compared with the one without authentication on its own bus
BASELINE = {"plain": "plain", "classic": "plain", "plain_fd": "plain_fd", "fd": "plain_fd"}
SKIP = 100


def scenario_for(variant: str):
    """The demo scenario on the variant's bus (classic CAN, or CAN FD for ``*fd``)."""
    sc = default_scenario()
    fd = variant in ("fd", "plain_fd")
    return dataclasses.replace(sc, bus=cp.BusConfig(fd=True)) if fd else sc


def record(variant: str, seconds: float, folder: Path, realtime: bool = False
           ) -> tuple[list, float, Path | None]:
    """The periods' input frames of one run, its rms_e_tail, its key file.

    Lock-step: the frames each step delivered (``LockstepServer.feed_all``). Real time
    (``realtime``): the frames the controller's loop received between two ticks
    (:func:`firmware_py.runtime.loop.run_realtime`'s ``receive_until``), so the
    real-time shell takes a real-time run's frames, without the lock-step protocol's
    Step frames (and the StepDone answers)."""
    batches: list[list] = []
    auth = None if variant.startswith("plain") else throwaway_auth(folder / variant)
    if realtime:
        original_wait = loop_module.receive_until

        def waiting(bus, deadline, now, handle, **kw):
            batch: list = []
            batches.append(batch)

            def take(msg, t):
                batch.append(copy.copy(msg))
                handle(msg, t)

            return original_wait(bus, deadline, now, take, **kw)

        loop_module.receive_until = waiting
        try:
            res = run_hil(scenario_for(variant), duration_s=seconds, auth=auth, realtime=True)
        finally:
            loop_module.receive_until = original_wait
    else:
        original = LockstepServer.feed_all

        def recording(self, msgs):
            batches.append(list(msgs))
            return original(self, msgs)

        LockstepServer.feed_all = recording
        try:
            res = run_hil(scenario_for(variant), duration_s=seconds, auth=auth)
        finally:
            LockstepServer.feed_all = original
    return batches, rms_e_tail(res), (Path(auth.key_file) if auth else None)


def rms_e_tail(res) -> float:
    """The run's RMS position error over its last quarter [m] (the demo's ``rms_e_tail``)."""
    e = res.pos_err
    return float(np.sqrt(np.mean(e[3 * len(e) // 4:] ** 2))) if e.size else float("nan")


def server_for(variant: str, key: Path | None) -> LockstepServer:
    """A fresh lock-step server around a fresh controller core of ``variant``."""
    sc = scenario_for(variant)
    node = None
    if key is not None:
        node = SecureNode(["Controller"], sc.bus or cp.BusConfig(), load_key_file(key),
                          tempfile.mkdtemp(prefix="bench-auth-"), create=True)
    return LockstepServer(ControllerCore(sc.controller, auth=node))


class BusShell:
    """The real-time loop's period on python-can's virtual bus: the period's frames
    received one by one (``bus.recv``), each handed to the core (``core.handle``), the
    tick, its frames sent (``bus.send``), as :func:`firmware_py.runtime.loop.run_realtime`
    does; a feeder puts the period's frames on the bus before the period (not timed)."""

    def __init__(self, core: ControllerCore, channel: str) -> None:
        self.core = core
        self.feeder = can.Bus(interface="virtual", channel=channel)
        self.bus = can.Bus(interface="virtual", channel=channel)

    def load(self, batch: list) -> None:
        for m in batch:
            self.feeder.send(m)
        while self.feeder.recv(0) is not None:     # what the last period sent
            pass

    def period(self, n: int, now: float) -> None:
        recv, handle, send = self.bus.recv, self.core.handle, self.bus.send
        for _ in range(n):
            handle(recv(0), now)
        for frame in self.core.tick(now):
            send(frame)

    def close(self) -> None:
        self.feeder.shutdown()
        self.bus.shutdown()


def replay(recorded: dict[str, tuple[list, float, Path | None]],
           shell: str = "lockstep") -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """Per variant and period the time [us] a fresh core takes for that period's frames:
    its lock-step shell's ``feed_all`` (``shell="lockstep"``) or the real-time loop's
    period with the bus's receive and send (``"realtime"``, :class:`BusShell`); and each
    core's state at the end (the runs must have run the law: ``running``).

    The variants take turns period by period (the order rotating), so that a slower
    spell of a shared machine falls on all of them alike."""
    names = list(recorded)
    shells = {v: (BusShell(server_for(v, rec[2]).core, f"bench-auth-{v}")
                  if shell == "realtime" else server_for(v, rec[2]))
              for v, rec in recorded.items()}
    n = min(len(rec[0]) for rec in recorded.values())
    times = {v: np.empty(n) for v in names}
    clock = time.perf_counter
    gc.collect()
    # as in the real-time loop ([runtime] collector = "frozen", can_protocol.collector):
    # no automatic collector pass inside a period; the young passes run in its slack
    gc.disable()
    try:
        for i in range(n):
            k = i % len(names)
            for v in names[k:] + names[:k]:
                batch = recorded[v][0][i]
                if shell == "realtime":
                    bus_shell = shells[v]
                    bus_shell.load(batch)
                    now = 0.002 * i
                    t0 = clock()
                    bus_shell.period(len(batch), now)
                else:
                    feed_all = shells[v].feed_all
                    t0 = clock()
                    feed_all(batch)
                times[v][i] = clock() - t0
                if gc.get_count()[0] > 2000:
                    gc.collect(0)
    finally:
        gc.enable()
        if shell == "realtime":
            for bus_shell in shells.values():
                bus_shell.close()
    cores = {v: sh.core for v, sh in shells.items()}
    return {v: t * 1e6 for v, t in times.items()}, {v: c.state for v, c in cores.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=4.0)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        # each shell takes the frames of a run of its own kind
        recorded = {sh: {v: record(v, args.seconds, Path(tmp) / sh, sh == "realtime")
                         for v in VARIANTS} for sh in SHELLS}
        stats = {(sh, v): [] for sh in SHELLS for v in VARIANTS}
        states = {(sh, v): set() for sh in SHELLS for v in VARIANTS}
        for _ in range(args.rounds):
            for sh in SHELLS:
                times, ends = replay(recorded[sh], sh)
                for v, t in times.items():
                    t = t[SKIP:]
                    stats[sh, v].append({"p50": np.percentile(t, 50),
                                         "p90": np.percentile(t, 90),
                                         "p99": np.percentile(t, 99),
                                         "mean": float(t.mean())})
                    states[sh, v].add(ends[v])
    keys = ("p50", "p90", "p99", "mean")
    for sh in SHELLS:
        for v in VARIANTS:
            base = BASELINE[v]
            ref = {k: statistics.median(r[k] for r in stats[sh, base]) for k in keys}
            med = {k: statistics.median(r[k] for r in stats[sh, v]) for k in keys}
            per_round = [round(r["mean"] / p["mean"], 3)
                         for r, p in zip(stats[sh, v], stats[sh, base], strict=True)]
            batches = recorded[sh][v][0][SKIP:]
            print(json.dumps({
                "shell": sh, "variant": v, "against": base, "rounds": args.rounds,
                "periods": len(batches),
                "frames_per_period": round(sum(map(len, batches)) / max(len(batches), 1), 2),
                **{f"cycle_{k}_us": round(med[k], 2) for k in keys},
                **{f"ratio_{k}": round(med[k] / ref[k], 3) for k in keys},
                "ratio_mean_per_round": per_round, "final_states": sorted(states[sh, v]),
                "rms_e_tail": recorded[sh][v][1]}))


if __name__ == "__main__":
    main()
