"""Start-up of the controller: cold (empty kernel cache) and warm, side by side (JSON lines).

Each start is a fresh interpreter that imports the runtime and builds a
``ControllerCore`` on the demo's configuration (``hil_bench/scenarios/hil_demo.toml``, or
``--config``), the kernel cache in a temporary directory (``FIRMWARE_PY_CACHE_DIR``):

* ``startup_cold``: the directory is empty, every kernel is compiled into it;
* ``startup_warm``: the same directory again, every kernel is loaded from it.

``build_s`` is the core's construction (its warm-up runs every kernel), ``process_s``
the process's age when the core is built (interpreter, imports and build),
``compiled`` / ``loaded`` the kernel signatures compiled into or loaded from the cache;
``ratio`` is cold over warm ``process_s``. ``--repeat N`` alternates N cold and N warm
starts and reports the medians.

Run: ``nice -n 10 python benchmarks/bench_startup.py [--repeat 1] [--config F]``.
The machine is shared; the numbers are noisy.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "hil_bench" / "scenarios" / "hil_demo.toml"

CHILD = """import json, sys
from firmware_py.control.registry import load_controller_config
from firmware_py.runtime.startup import build_timed
core, report = build_timed(load_controller_config(sys.argv[1]))
print(json.dumps({"build_s": report.seconds, "process_s": report.process_age_s,
                  "compiled": len(report.kernels.compiled),
                  "loaded": len(report.kernels.loaded),
                  "uncached": len(report.kernels.uncached)}))
"""


def _start(config: Path, cache: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["FIRMWARE_PY_CACHE_DIR"] = str(cache)
    done = subprocess.run([sys.executable, "-c", CHILD, str(config)], env=env,
                          capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def _row(name: str, runs: list[dict], config: Path) -> dict:
    row = {"name": name, "config": str(config.relative_to(ROOT) if config.is_relative_to(ROOT)
                                       else config), "runs": len(runs)}
    for key in ("build_s", "process_s"):
        row[key] = round(statistics.median(r[key] for r in runs), 2)
    for key in ("compiled", "loaded", "uncached"):
        row[key] = max(r[key] for r in runs)
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", type=Path, default=DEMO)
    parser.add_argument("--repeat", type=int, default=1)
    args = parser.parse_args()
    cold: list[dict] = []
    warm: list[dict] = []
    for _ in range(args.repeat):
        with tempfile.TemporaryDirectory(prefix="bench-startup-") as tmp:
            cold.append(_start(args.config, Path(tmp)))
            warm.append(_start(args.config, Path(tmp)))
    rows = [_row("startup_cold", cold, args.config), _row("startup_warm", warm, args.config)]
    for row in rows:
        print(json.dumps(row), flush=True)
    print(json.dumps({"name": "startup_ratio",
                      "ratio": round(rows[0]["process_s"] / rows[1]["process_s"], 1)}),
          flush=True)


if __name__ == "__main__":
    main()
