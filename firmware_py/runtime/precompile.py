"""``firmware-py precompile``: fill the kernel cache for a configuration, at install time.

Builds a :class:`~firmware_py.runtime.core.ControllerCore` for each configuration (its
warm-up runs every kernel of the law and the estimator the controller will use), so the
kernels are compiled into the cache of :mod:`firmware_py.kernel_cache`; then a fresh
process builds the same cores again and must load every kernel from that cache.

Exit status: 0 done and verified; 1 the fresh process still compiled something (the
cache is not effective); 2 (raised to the command line) a bad configuration or an
unwritable cache directory.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import tomllib
from pathlib import Path
from typing import TextIO

from firmware_py.control.registry import load_controller_config
from firmware_py.kernel_cache import CacheInfo
from firmware_py.runtime.startup import KernelCensus, build_timed

__all__ = ["precompile", "shipped_configs"]


def shipped_configs() -> list[Path]:
    """The scenario files installed with the package that the controller process runs
    (``[scenario] system = "ball"``: every law of the robot the project ships; the hoop's
    scenarios are simulated offline only)."""
    root = Path(__file__).resolve().parents[2] / "hil_bench" / "scenarios"
    out = []
    for path in sorted(root.glob("*.toml")):
        with path.open("rb") as f:
            if tomllib.load(f).get("scenario", {}).get("system") == "ball":
                out.append(path)
    return out


def _build_all(configs: list[Path]) -> tuple[KernelCensus, list[float]]:
    total = KernelCensus()
    seconds = []
    for path in configs:
        _, report = build_timed(load_controller_config(path))
        seconds.append(report.seconds)
        total.loaded += report.kernels.loaded
        total.compiled += report.kernels.compiled
        total.uncached += report.kernels.uncached
    return total, seconds


def _fresh_process(configs: list[Path], cache: CacheInfo) -> dict:
    """Build the cores in a new interpreter, pointed at the same cache base."""
    env = {**os.environ, "FIRMWARE_PY_CACHE_DIR": str(cache.base)}
    done = subprocess.run([sys.executable, "-m", "firmware_py.runtime.precompile",
                           *map(str, configs)], capture_output=True, text=True,
                          env=env, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"verification process failed (rc {done.returncode}):\n"
                           f"{done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def precompile(configs: list[Path], cache: CacheInfo, out: TextIO = sys.stdout,
               verify: bool = True) -> int:
    """Compile the controller's kernels for ``configs`` into ``cache``; report on ``out``.

    Returns the exit status (0, or 1 when a fresh process still compiles).
    """
    print(f"kernel cache: {cache.path} (base from {cache.source}; key {cache.key} over "
          f"{cache.sources} kernel source files, numba/llvmlite/numpy versions, CPU)", file=out)
    others = sorted(d.name for d in cache.base.iterdir() if d.is_dir() and d.name != cache.key)
    if others:
        print(f"  {len(others)} other kernel versions in {cache.base} ({', '.join(others)}): "
              "delete them once no installed version uses them", file=out)
    for path in configs:   # all loaded before the long part: a bad file fails fast
        load_controller_config(path)
    t0 = time.perf_counter()
    census, seconds = _build_all(configs)
    wall = time.perf_counter() - t0
    for path, s in zip(configs, seconds, strict=True):
        print(f"  {path}: controller core built in {s:.1f} s", file=out)
    for label in sorted(census.compiled):
        print(f"  compiled  {label}", file=out)
    for label in sorted(census.loaded):
        print(f"  cached    {label}", file=out)
    for label in sorted(census.uncached):
        print(f"  in memory {label} (no cache=True: compiled at every start)", file=out)
    print(f"compiled {len(census.compiled)} kernel signatures, {len(census.loaded)} already "
          f"cached, {len(census.uncached)} not cacheable, in {wall:.1f} s", file=out)
    result = {"cache": str(cache.path), "compiled": len(census.compiled),
              "already_cached": len(census.loaded), "not_cacheable": len(census.uncached),
              "seconds": round(wall, 3)}
    status = 0
    if verify:
        fresh = _fresh_process(configs, cache)
        result["fresh_process"] = fresh
        print(f"fresh process: built in {fresh['seconds']:.1f} s, {fresh['loaded']} loaded "
              f"from the cache, {fresh['compiled']} compiled", file=out)
        if fresh["compiled"]:
            print("error: a fresh process still compiles kernels: "
                  + ", ".join(fresh["compiled_labels"]), file=out)
            status = 1
    print(json.dumps(result), file=out)
    return status


def _check(argv: list[str]) -> int:
    t0 = time.perf_counter()
    census, _ = _build_all([Path(a) for a in argv])
    print(json.dumps({"seconds": round(time.perf_counter() - t0, 3),
                      "loaded": len(census.loaded), "compiled": len(census.compiled),
                      "compiled_labels": census.compiled, "uncached": len(census.uncached)}))
    return 0


if __name__ == "__main__":
    sys.exit(_check(sys.argv[1:]))
