"""The demo's lock-step speed per drive family, side by side (JSON lines).

The lock-step run of ``hil-bench demo`` (``run_hil`` with sensor noise, seed 1, the
scenario's whole duration unless ``--seconds``) for each drive family's demo scenario:
native (``hil_demo.toml``), ODrive (``hil_demo_odrive.toml``), moteus
(``hil_demo_moteus.toml``) and CubeMars (``hil_demo_cubemars.toml``), alternated
``--rounds`` times in one process so that machine load hits them alike. Per run: the
demo's ``realtime_factor`` (simulated seconds per wall second) and
``realtime_factor_cpu`` (per CPU second of this process); per round, each family's
factors over the native one's of the same round, and at the end the median of those
ratios and the ratio of each family's best round to native's best (the rounds least
slowed by other load). The goal: every family at least 2/3 of native. Read the ratios,
not the digits, on a shared machine.
Usage: ``python benchmarks/bench_drive_families.py [--rounds 3] [--seconds S]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

from hil_bench.hil.run import run_hil
from hil_bench.scenario import load_scenario

_SCENARIOS = Path(__file__).resolve().parents[1] / "hil_bench" / "scenarios"
FAMILIES = {"native": _SCENARIOS / "hil_demo.toml",
            "odrive": _SCENARIOS / "hil_demo_odrive.toml",
            "moteus": _SCENARIOS / "hil_demo_moteus.toml",
            "cubemars": _SCENARIOS / "hil_demo_cubemars.toml"}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=None,
                    help="plant time per run (default: the scenario's duration, as the demo)")
    args = ap.parse_args()
    scenarios = {name: load_scenario(path) for name, path in FAMILIES.items()}
    for sc in scenarios.values():            # compile and warm up
        run_hil(sc, duration_s=0.2, noise=True, seed=1)
    ratios: dict[str, dict[str, list[float]]] = {
        n: {"wall": [], "cpu": []} for n in FAMILIES if n != "native"}
    best = {n: [0.0, 0.0] for n in FAMILIES}
    for r in range(args.rounds):
        row: dict[str, tuple[float, float]] = {}
        for name, sc in scenarios.items():
            res = run_hil(sc, duration_s=args.seconds, noise=True, seed=1)
            row[name] = (res.realtime_factor, res.realtime_factor_cpu)
            best[name] = [max(b, x) for b, x in zip(best[name], row[name], strict=True)]
            print(json.dumps({"name": name, "round": r,
                              "completed": res.final_state == "running",
                              "realtime_factor": round(res.realtime_factor, 2),
                              "realtime_factor_cpu": round(res.realtime_factor_cpu, 2)}),
                  flush=True)
        wall0, cpu0 = row["native"]
        for name, acc in ratios.items():
            acc["wall"].append(row[name][0] / wall0)
            acc["cpu"].append(row[name][1] / cpu0)
            print(json.dumps({"name": f"{name}/native", "round": r,
                              "wall": round(acc["wall"][-1], 3),
                              "cpu": round(acc["cpu"][-1], 3)}), flush=True)
    # the best round of each family is the one least slowed by the machine's other load
    for name, acc in ratios.items():
        print(json.dumps({"name": f"{name}/native", "median_wall": round(
            statistics.median(acc["wall"]), 3), "median_cpu": round(
            statistics.median(acc["cpu"]), 3), "best_wall": round(
            best[name][0] / best["native"][0], 3), "best_cpu": round(
            best[name][1] / best["native"][1], 3), "rounds": args.rounds}), flush=True)


if __name__ == "__main__":
    main()
