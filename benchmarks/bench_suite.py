"""The README's test command on clean clones, this commit against another, side by side.

Each run clones the commit afresh (``git clone`` of this repository, then a checkout), so
that, as on CI's fresh machine, nothing is compiled yet: ``XDG_CACHE_HOME`` points into
the run's folder (the kernel cache, keyed on the kernels' sources and not on the clone,
starts empty) and the guest's cache directory is new too (only the guest's kernel, a
downloaded package, is copied in, to keep the network out of the
figure). The runs alternate (base, head, base, head, ...) so that the machine's load
hits both alike. Each run is ``python3 -m pytest`` with ``CI=true`` (as ``.ci/run`` runs
it: a missing guest fails instead of skipping) and the clone first on ``PYTHONPATH``.

Output, one JSON line per run: the side, the commit, the wall time, pytest's exit status,
its summary counts and the number of tests collected; then one line with each side's
median wall time and ``head_over_base`` (below 1: this commit's suite is faster).

A side may run under an interpreter of its own (``--base-python``, ``--head-python``: a
virtual environment's ``python``, with the commit's dependencies installed): its clone is
then installed in that environment (``pip install --no-deps -e``) before its run and the
environment's ``bin`` comes first on ``PATH``. A commit whose SocketCAN tests do not hand
``PYTHONPATH`` to the guest (``b51e73e`` and others before the guest kept the host's
checkout) needs that: under the host's interpreter its guest runs the *installed*
checkout's code, and its guest cases fail or time out.

Usage: ``python benchmarks/bench_suite.py --base COMMIT [--rounds 2] [--head COMMIT]
[--keep DIR] [--base-python PY]``. The load average at the start and the end of each run
is printed with it.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SUMMARY = re.compile(r"(\d+) (passed|failed|skipped|xpassed|xfailed|errors?|deselected|warnings?)")
COLLECTED = (re.compile(r"collected (\d+) items"), re.compile(r"\[(\d+) items?\]"))


def _git(*args: str, cwd: Path = ROOT) -> str:
    return subprocess.run(["git", "-C", str(cwd), *args], check=True, capture_output=True,
                          text=True).stdout.strip()


def clean_clone(rev: str, path: Path) -> str:
    """A fresh clone of this repository at ``rev`` in ``path``; its full commit id."""
    sha = _git("rev-parse", "--verify", f"{rev}^{{commit}}")
    shutil.rmtree(path, ignore_errors=True)
    subprocess.run(["git", "clone", "--quiet", "--no-checkout", str(ROOT), str(path)],
                   check=True)
    subprocess.run(["git", "-C", str(path), "checkout", "--quiet", "--detach", sha], check=True)
    return sha


def _fresh_vm_cache(path: Path) -> Path:
    from hil_bench.vmcan import cache_dir

    shutil.rmtree(path, ignore_errors=True)
    path.mkdir(parents=True)
    kernel = cache_dir() / "kernel"
    if kernel.is_dir():
        shutil.copytree(kernel, path / "kernel")
    return path


def parse_counts(output: str) -> dict[str, int]:
    """pytest's final counts (``2132 passed, 1 skipped in ...``) and the number collected."""
    counts: dict[str, int] = {}
    tail = [line for line in output.splitlines() if re.search(r" in [\d.]+s", line)]
    for n, what in SUMMARY.findall(tail[-1] if tail else ""):
        counts[what.rstrip("s") if what.startswith("error") else what] = int(n)
    for pattern in COLLECTED:
        found = pattern.findall(output)
        if found:
            counts["collected"] = int(found[-1])
            break
    return counts


def run_suite(clone: Path, vm_cache: Path, log: Path, timeout_s: float,
              python: str = sys.executable) -> dict:
    # a new XDG cache: the kernel cache (keyed on the kernels' sources, not on the clone)
    # and matplotlib's font cache start empty, as on a fresh machine
    env = {**os.environ, "CI": "true", "PYTHONPATH": str(clone),
           "SPHERE_HIL_VM_CACHE": str(vm_cache), "XDG_CACHE_HOME": str(vm_cache / "xdg")}
    if python != sys.executable:
        # the clone installed in the side's own environment, its console scripts first
        subprocess.run([python, "-m", "pip", "install", "--quiet", "--no-deps", "-e",
                        str(clone)], check=True, capture_output=True)
        bin_dir = str(Path(python).parent)
        env.update(PATH=f"{bin_dir}:{env.get('PATH', '')}", VIRTUAL_ENV=str(Path(bin_dir).parent))
    load0 = os.getloadavg()[0]
    start = time.monotonic()
    with open(log, "w") as out:
        try:
            # Ctrl-C as in a terminal, even where this script was started with it ignored
            rc = subprocess.run([python, "-m", "pytest"], cwd=clone, env=env,
                                stdout=out, stderr=subprocess.STDOUT, timeout=timeout_s,
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL)
                                ).returncode
        except subprocess.TimeoutExpired:
            rc = "timeout"
    wall = time.monotonic() - start
    return {"wall_s": round(wall, 1), "rc": rc, "load_start": round(load0, 2),
            "load_end": round(os.getloadavg()[0], 2),
            **parse_counts(log.read_text(errors="replace"))}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, help="the commit to compare with")
    ap.add_argument("--head", default="HEAD", help="this side's commit (default HEAD)")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--keep", type=Path, default=None,
                    help="folder for the clones and logs (default: a new temporary one)")
    ap.add_argument("--timeout", type=float, default=5400.0, help="per run, seconds")
    ap.add_argument("--sides", nargs="+", choices=("base", "head"), default=["base", "head"],
                    help="run only these sides (e.g. head alone, to check it first)")
    for side in ("base", "head"):
        ap.add_argument(f"--{side}-python", default=sys.executable,
                        help=f"the {side} side's interpreter (a virtual environment's python)")
    args = ap.parse_args(argv)
    work = args.keep or Path(tempfile.mkdtemp(prefix="bench-suite-"))
    work.mkdir(parents=True, exist_ok=True)
    walls: dict[str, list[float]] = {"base": [], "head": []}
    for k in range(args.rounds):
        for side, rev in (("base", args.base), ("head", args.head)):
            if side not in args.sides:
                continue
            clone = work / f"{side}-{k}"
            sha = clean_clone(rev, clone)
            vm_cache = _fresh_vm_cache(work / f"{side}-{k}-vm-cache")
            res = run_suite(clone, vm_cache, work / f"{side}-{k}.log", args.timeout,
                            getattr(args, f"{side}_python"))
            walls[side].append(res["wall_s"])
            print(json.dumps({"round": k, "side": side, "commit": sha[:10], **res,
                              "log": str(work / f"{side}-{k}.log")}), flush=True)
    med = {side: statistics.median(w) for side, w in walls.items() if w}
    if len(med) == 2:
        print(json.dumps({"base_wall_median_s": med["base"], "head_wall_median_s": med["head"],
                          "head_over_base": round(med["head"] / med["base"], 3)}), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
