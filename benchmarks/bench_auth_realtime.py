"""The real-time control loop's CPU per period with authentication, side by side with the
loop without it, in one run (JSON lines).

Each run is the demo scenario (``hil_demo.toml``) in real time, in-process on python-can's
virtual bus (:func:`hil_bench.hil.run.run_hil` with ``realtime=True``): the controller's
fixed-rate loop (:func:`firmware_py.runtime.loop.run_realtime`, 500 Hz) in one thread, the
emulator's wall-clock loop in another. The figure is the loop's own CPU time per period
(``LoopStats.cpu_mean_us`` and ``cpu_p50_us``, the loop thread's ``time.thread_time``
from one tick's end to the next, over the loop's last 2000 periods: start-up excluded):
all of a period's work as the robot's loop does it (each frame received and handed to
the core, the tick, the frames sent, the loop's statistics, the collector's pass in the
slack), not the time it slept or waited for the interpreter. Unlike a wall-clock figure it is
not charged with the emulator thread's work or a neighbour's, though both still share
the core's caches. (One interpreter for both threads: the collector's passes in the
controller's slack also cover the emulator's allocations, which a robot's controller
process does not see.)

The variants, as in ``bench_auth_cycle.py``: ``plain`` and ``classic`` on classic CAN,
``plain_fd`` and ``fd`` on CAN FD; each authenticated one against the one without
authentication on its own bus (``against``). A round runs each variant once, in a rotated
order; the ratio is taken per round (the two runs minutes apart at most), and the
median over the rounds is reported with the range. Also per variant: the loop's compute
p50/p99 (tick to last frame sent, wall clock), its overruns, the run's final state and
``rms_e_tail`` (within 1.05x of the run without authentication is the goal).

Run: ``nice -n 5 python benchmarks/bench_auth_realtime.py [--rounds 5] [--seconds 6]``
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
from pathlib import Path

from bench_auth_cycle import BASELINE, VARIANTS, rms_e_tail, scenario_for

from hil_bench.hil.auth import throwaway_auth
from hil_bench.hil.run import run_hil


def run_variant(variant: str, seconds: float, folder: Path) -> dict:
    """One real-time run of the demo: the loop's figures and the outcome."""
    auth = None if variant.startswith("plain") else throwaway_auth(folder / variant)
    res = run_hil(scenario_for(variant), duration_s=seconds, realtime=True, auth=auth)
    loop = res.loop
    return {"cpu_mean_us": loop.cpu_mean_us, "cpu_p50_us": loop.cpu_p50_us,
            "compute_p50_us": loop.compute_p50_us, "compute_p99_us": loop.compute_p99_us,
            "overruns": loop.overruns,
            "ticks": loop.ticks, "final_state": res.final_state,
            "fault_reason": res.fault_reason, "rms_e_tail": rms_e_tail(res)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=6.0)
    args = ap.parse_args()
    runs: dict[str, list[dict]] = {v: [] for v in VARIANTS}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            k = r % len(VARIANTS)
            for v in VARIANTS[k:] + VARIANTS[:k]:
                runs[v].append(run_variant(v, args.seconds, Path(tmp)))
    for v in VARIANTS:
        base = runs[BASELINE[v]]
        ratios = {k: [a[k] / b[k] for a, b in zip(runs[v], base, strict=True)]
                  for k in ("cpu_mean_us", "cpu_p50_us")}
        tails = [a["rms_e_tail"] / b["rms_e_tail"] for a, b in zip(runs[v], base, strict=True)]
        med = {k: statistics.median(x[k] for x in runs[v])
               for k in ("cpu_mean_us", "cpu_p50_us", "compute_p50_us", "compute_p99_us",
                         "rms_e_tail")}
        print(json.dumps({
            "variant": v, "against": BASELINE[v], "rounds": args.rounds,
            "seconds": args.seconds,
            **{k: round(x, 2) if k != "rms_e_tail" else round(x, 6) for k, x in med.items()},
            **{f"ratio_{k}": round(statistics.median(r), 3) for k, r in ratios.items()},
            **{f"ratio_{k}_range": [round(min(r), 3), round(max(r), 3)]
               for k, r in ratios.items()},
            "ratio_rms_e_tail_max": round(max(tails), 4),
            "overruns": [x["overruns"] for x in runs[v]],
            "final_states": sorted({x["final_state"] for x in runs[v]}),
            "faults": sorted({x["fault_reason"] for x in runs[v] if x["fault_reason"]})}))


if __name__ == "__main__":
    main()
