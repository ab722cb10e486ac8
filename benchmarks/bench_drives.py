"""Lock-step HIL speed per drive family, side by side (JSON lines).

The ODrive demo scenario, the moteus demo scenario and the ODrive one with the native
drives (``[drives]`` removed), alternated ``--rounds`` times in one process so that
machine load hits them alike; per run: CPU seconds of this process per simulated second
and per control step (``parts_s`` split: emulator, controller, bus and glue). Read the
ratio, not the digits.
Usage: ``python benchmarks/bench_drives.py [--seconds 4] [--rounds 3]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

from hil_bench.hil.run import run_hil
from hil_bench.scenario import load_scenario

_SCENARIOS = Path(__file__).resolve().parents[1] / "hil_bench" / "scenarios"
SCENARIO = _SCENARIOS / "hil_demo_odrive.toml"
MOTEUS = _SCENARIOS / "hil_demo_moteus.toml"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    odrive = load_scenario(SCENARIO)
    profiles = {"odrive": odrive, "moteus": load_scenario(MOTEUS),
                "sphere": dataclasses.replace(odrive, drives=None)}
    for p in profiles.values():            # compile and warm up
        run_hil(p, duration_s=0.2)
    for r in range(args.rounds):
        for name, sc in profiles.items():
            res = run_hil(sc, duration_s=args.seconds)
            steps = max(res.steps, 1)
            print(json.dumps({
                "name": f"lockstep_{name}", "round": r, "completed": res.final_state == "running",
                "realtime_factor_cpu": round(res.realtime_factor_cpu, 2),
                "cpu_us_per_step": round(res.cpu_s / steps * 1e6, 1),
                **{k: round(v / steps * 1e6, 1) for k, v in res.parts_s.items()},
            }), flush=True)


if __name__ == "__main__":
    main()
