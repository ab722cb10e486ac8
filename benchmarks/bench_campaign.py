"""Campaign throughput: 1 against 2 LocalCluster workers in one run (JSON lines on stdout).

1. ``campaign_throughput``: the same ``--runs`` runs of a spec (default: the shipped quick
   spec, 4 s runs) through ``run_campaign`` on a fresh LocalCluster of 1 and then 2 worker
   processes (one thread each, warmed before the clock starts), each into its own store:
   ``runs_per_s`` per worker count and ``speedup`` (2 over 1; the goal on 2 cores is 1.7).
2. ``scheduling_overhead``: ``--noops`` no-op tasks on the 2-worker cluster, the wall time
   per task, against the mean wall time of one run: ``overhead_pct`` (goal < 5 %).
The load average before and after each part is printed: the machine is shared, so every
figure is noisy, and a speed-up measured while other jobs hold the cores says more about
them than about the engine.

Run: ``python benchmarks/bench_campaign.py [--spec quick] [--runs 16] [--noops 200]``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path


def _noop(i: int) -> int:
    return i


def _cluster(n: int):
    from distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                           dashboard_address=":0")
    return Client(cluster), cluster


def main() -> None:
    from hil_bench.campaign.engine import run_campaign, warm
    from hil_bench.campaign.spec import load_spec
    from hil_bench.campaign.store import Store

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default="quick")
    ap.add_argument("--runs", type=int, default=16, help="runs per worker count (<= spec's)")
    ap.add_argument("--noops", type=int, default=200)
    args = ap.parse_args()
    spec = load_spec(args.spec)
    n_laws = len(spec.campaign.laws)
    limit = max(1, args.runs // n_laws)
    rates = {}
    run_walls: list[float] = []
    tmp = Path(tempfile.mkdtemp(prefix="bench_campaign_"))
    for n in (1, 2):
        client, cluster = _cluster(n)
        try:
            client.run(warm, spec)
            load0 = os.getloadavg()
            res = run_campaign(spec, tmp / f"w{n}", client=client, limit=limit,
                               progress=False)
            load1 = os.getloadavg()
            rows = Store(tmp / f"w{n}").rows()
            run_walls += [r["wall_s"] for r in rows]
            rates[n] = res.new / res.wall_s
            print(json.dumps({"bench": "campaign_throughput", "workers": n, "runs": res.new,
                              "wall_s": round(res.wall_s, 3),
                              "runs_per_s": round(rates[n], 4),
                              "mean_run_wall_s": round(statistics.mean(
                                  r["wall_s"] for r in rows), 4),
                              # busy share: run time summed over workers x wall
                              "efficiency": round(sum(r["wall_s"] for r in rows)
                                                  / (n * res.wall_s), 4),
                              "loadavg_before": load0, "loadavg_after": load1}), flush=True)
            if n == 2:
                client.gather(client.map(_noop, range(20), pure=False))   # warm the path
                t0 = time.perf_counter()
                client.gather(client.map(_noop, range(args.noops), pure=False))
                per = (time.perf_counter() - t0) / args.noops
                mean_run = statistics.mean(run_walls)
                print(json.dumps({"bench": "scheduling_overhead", "workers": 2,
                                  "noop_tasks": args.noops,
                                  "per_task_ms": round(1e3 * per, 3),
                                  "mean_run_s": round(mean_run, 4),
                                  "overhead_pct": round(100 * per / mean_run, 3),
                                  "loadavg": os.getloadavg()}), flush=True)
        finally:
            client.close()
            cluster.close()
    print(json.dumps({"bench": "campaign_speedup", "speedup_2_over_1":
                      round(rates[2] / rates[1], 3), "goal": 1.7}), flush=True)


if __name__ == "__main__":
    main()
