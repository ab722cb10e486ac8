"""The controller's control cycle with authentication, side by side with the cycle without
it, in one run (JSON lines).

The cycle is what the controller does per period: its receive path (with
authentication: every frame admitted by the secure node, the stream authenticators
checked), the estimator, the law, its send path (MACs, windows, authenticators). It is
measured on the frames of a real run: a lock-step run of the demo scenario
(``hil_demo.toml``, in-process on the virtual bus, :func:`hil_bench.hil.run.run_hil`)
per variant records the frames each period delivered to the controller; then, per round
and interleaved, a fresh controller core of each variant takes them again period by
period (:class:`firmware_py.runtime.lockstep.LockstepServer.feed_all`, what the lock-step
shell calls), timed with ``perf_counter`` around each period, with the collector's passes
between periods, not in them (as the real-time loop runs them). The variants: without
authentication (``plain``), with it on classic CAN (``classic``: in-frame ArmCmd, stream
windows, cryptographic PDUs) and on CAN FD (``fd``: a MAC in every frame).

Per variant, over the periods after the first 100 (start-up: the freshness files'
fsync), the median over the rounds of p50, p90, p99 and the mean, and each one's ratio to
the plain cycle's; also the run's ``rms_e_tail`` (the outcome must not change).

Run: ``nice -n 5 python benchmarks/bench_auth_cycle.py [--rounds 5] [--seconds 4]``
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import json
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

import can_protocol as cp
from can_protocol.secoc import load_key_file
from can_protocol.secoc.node import SecureNode
from firmware_py.runtime.core import ControllerCore
from firmware_py.runtime.lockstep import LockstepServer
from hil_bench.hil.auth import throwaway_auth
from hil_bench.hil.run import run_hil
from hil_bench.hil.setup import default_scenario

VARIANTS = ("plain", "classic", "fd")
SKIP = 100


def _scenario(variant: str):
    sc = default_scenario()
    return dataclasses.replace(sc, bus=cp.BusConfig(fd=True)) if variant == "fd" else sc


def record(variant: str, seconds: float, folder: Path) -> tuple[list, float, Path | None]:
    """The periods' input frames of one run, its rms_e_tail, its key file."""
    batches: list[list] = []
    original = LockstepServer.feed_all

    def recording(self, msgs):
        batches.append(list(msgs))
        return original(self, msgs)

    auth = None if variant == "plain" else throwaway_auth(folder / variant)
    LockstepServer.feed_all = recording
    try:
        res = run_hil(_scenario(variant), duration_s=seconds, auth=auth)
    finally:
        LockstepServer.feed_all = original
    e = res.pos_err
    tail = float(np.sqrt(np.mean(e[3 * len(e) // 4:] ** 2))) if e.size else float("nan")
    return batches, tail, (Path(auth.key_file) if auth else None)


def replay(variant: str, batches: list, key: Path | None) -> np.ndarray:
    """Per period the time [us] a fresh core of ``variant`` takes for its frames."""
    sc = _scenario(variant)
    node = None
    if key is not None:
        node = SecureNode(["Controller"], sc.bus or cp.BusConfig(), load_key_file(key),
                          tempfile.mkdtemp(prefix="bench-auth-"), create=True)
    server = LockstepServer(ControllerCore(sc.controller, auth=node))
    clock = time.perf_counter
    times = np.empty(len(batches))
    gc.collect()
    # as in the real-time loop ([runtime] collector = "frozen", can_protocol.collector):
    # no automatic collector pass inside a period; the young passes run in its slack
    gc.disable()
    try:
        for i, batch in enumerate(batches):
            t0 = clock()
            server.feed_all(batch)
            times[i] = clock() - t0
            if gc.get_count()[0] > 2000:
                gc.collect(0)
    finally:
        gc.enable()
    return times * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=4.0)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        recorded = {v: record(v, args.seconds, Path(tmp)) for v in VARIANTS}
        stats: dict[str, list[dict]] = {v: [] for v in VARIANTS}
        for _ in range(args.rounds):
            for v in VARIANTS:
                t = replay(v, recorded[v][0], recorded[v][2])[SKIP:]
                stats[v].append({"p50": np.percentile(t, 50), "p90": np.percentile(t, 90),
                                 "p99": np.percentile(t, 99), "mean": float(t.mean())})
    keys = ("p50", "p90", "p99", "mean")
    plain = {k: statistics.median(r[k] for r in stats["plain"]) for k in keys}
    for v in VARIANTS:
        med = {k: statistics.median(r[k] for r in stats[v]) for k in keys}
        per_round = [round(r["mean"] / p["mean"], 3)
                     for r, p in zip(stats[v], stats["plain"], strict=True)]
        print(json.dumps({
            "variant": v, "rounds": args.rounds, "periods": len(recorded[v][0]) - SKIP,
            **{f"cycle_{k}_us": round(med[k], 2) for k in keys},
            **{f"ratio_{k}": round(med[k] / plain[k], 3) for k in keys},
            "ratio_mean_per_round": per_round, "rms_e_tail": recorded[v][1]}))


if __name__ == "__main__":
    main()
