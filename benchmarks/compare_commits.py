"""This checkout against another commit, side by side: bench_runtime's control cycle and
lock-step step, interleaved, and the frame digests of both (JSON lines).

The other commit is checked out in a git worktree (built if missing) and run by the same
interpreter with that worktree first on ``PYTHONPATH`` (the worker checks that it
imported the project from there), or by ``--base-python`` (e.g. a venv with that
worktree installed editable). Two worker processes, one per checkout, take turns: base
round, head round, base round, ... so that the machine's load hits both alike. Each round
replays the same controller frames into a fresh core (``control_cycle``, one sample per
period) and runs the demo lock-step (``lockstep_500hz``, one sample per step).

Output, one JSON line each: per round and side the p50s; per case the pooled p50, p99
and mean of both sides, the CPU time per period or step (less sensitive to a loaded
machine than wall time), and ``speedup_*`` = base / head (above 1: this checkout is
faster); then ``frame_digests`` (benchmarks/frame_digest.py in both checkouts): whether
every case's frames, logs and run arrays are bit-identical, and, apart, the largest
difference of the bench's reference samples where those differ (``reference_max_abs_diff``:
reported, not a failure; see frame_digest.py).

Usage: ``python benchmarks/compare_commits.py --base COMMIT [--rounds 5]
[--worktree DIR] [--base-python PY] [--no-digests]``. Exit status 1 if a digest differs.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def _git(*args: str) -> str:
    return subprocess.run(["git", "-C", str(ROOT), *args], check=True, capture_output=True,
                          text=True).stdout.strip()


def ensure_worktree(rev: str, path: Path | None) -> Path:
    """The worktree of ``rev`` (created detached at ``path``, default under the temp dir)."""
    sha = _git("rev-parse", "--verify", f"{rev}^{{commit}}")
    path = path or Path(tempfile.gettempdir()) / f"sphere-hil-{sha[:10]}"
    if not (path / "firmware_py").is_dir():
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(path), sha],
                       check=True, stdout=subprocess.DEVNULL)
    head = subprocess.run(["git", "-C", str(path), "rev-parse", "HEAD"], check=True,
                          capture_output=True, text=True).stdout.strip()
    if head != sha:
        raise SystemExit(f"{path} is at {head[:10]}, not at {rev} ({sha[:10]})")
    return path


def _env(root: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(root), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env["SPHERE_HIL_EXPECT_ROOT"] = str(root)
    return env


class Worker:
    """One checkout's worker process, driven one round at a time over stdin/stdout."""

    def __init__(self, python: str, root: Path, args: argparse.Namespace) -> None:
        self.proc = subprocess.Popen(
            [python, str(Path(__file__).resolve()), "--worker",
             "--cycle-seconds", str(args.cycle_seconds),
             "--lockstep-seconds", str(args.lockstep_seconds)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=_env(root),
            cwd=str(root))
        self.ready = self._read()

    def _read(self) -> dict:
        line = self.proc.stdout.readline()
        if not line:
            raise SystemExit(f"worker exited with {self.proc.wait()}")
        return json.loads(line)

    def round(self) -> dict:
        self.proc.stdin.write("round\n")
        self.proc.stdin.flush()
        return self._read()

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(timeout=30)


def worker_main(args: argparse.Namespace) -> None:
    """The worker: import the project (from the expected checkout), record the frames once,
    then one round per line on stdin."""
    sys.path.insert(0, str(HERE))
    import firmware_py

    expect = os.environ.get("SPHERE_HIL_EXPECT_ROOT")
    where = Path(firmware_py.__file__).resolve().parent.parent
    if expect and where != Path(expect).resolve():
        raise SystemExit(f"imported the project from {where}, expected {expect}")
    import bench_runtime as br

    frames = br.controller_frames(args.cycle_seconds)
    br.lockstep_row(0.5)                             # warm: imports, first calls
    print(json.dumps({"ready": str(where)}), flush=True)
    for _ in sys.stdin:
        cycle, cycle_cpu_us = br.control_cycle_run(frames)
        lock = br.lockstep_row(args.lockstep_seconds)
        lock["cpu_us_per_step"] = lock["cpu_s"] / max(lock["n"], 1) * 1e6
        print(json.dumps({"control_cycle": cycle.tolist(), "lockstep": lock,
                          "control_cycle_cpu_us": cycle_cpu_us}), flush=True)


def _stats(x: np.ndarray) -> dict[str, float]:
    return {"p50_us": round(float(np.percentile(x, 50)), 2),
            "p99_us": round(float(np.percentile(x, 99)), 2),
            "mean_us": round(float(np.mean(x)), 2)}


def _ratios(base: dict[str, float], head: dict[str, float]) -> dict[str, float]:
    return {"speedup_" + k.removesuffix("_us"): round(base[k] / head[k], 3) for k in base}


def digests(python: str, root: Path, seconds: float, arrays: Path) -> list[dict]:
    out = subprocess.run([python, str(HERE / "frame_digest.py"), "--seconds", str(seconds),
                          "--arrays", str(arrays)],
                         check=True, capture_output=True, text=True, env=_env(root),
                         cwd=str(root)).stdout
    return [json.loads(line) for line in out.splitlines() if line.strip()]


def digest_verdict(base_d: dict[str, dict], head_d: dict[str, dict], base_arrays: Path,
                   head_arrays: Path) -> tuple[list[str], dict[str, float]]:
    """The cases whose frames, logs or run arrays differ (a case the base has and this
    checkout lacks among them; a case only this checkout has, a scenario the base cannot
    load, is new, not a difference), and for those whose bench-side reference samples
    differ, the largest difference [m, rad] (reported, not a failure: the reference is
    what the bench samples of the law, not what the runtime puts out)."""
    def output(row: dict | None) -> dict | None:
        return None if row is None else {k: v for k, v in row.items()
                                         if k != "reference_sha256"}

    names = sorted(base_d.keys())
    differ = [n for n in names if output(base_d.get(n)) != output(head_d.get(n))]
    ref_diff: dict[str, float] = {}
    for n in names:
        b, h = base_d.get(n, {}), head_d.get(n)
        if h is None or b.get("reference_sha256") == h.get("reference_sha256"):
            continue
        rb, rh = np.load(base_arrays / f"{n}_ref.npy"), np.load(head_arrays / f"{n}_ref.npy")
        ref_diff[n] = (float(np.max(np.abs(rb - rh))) if rb.shape == rh.shape
                       else float("inf"))
    return differ, ref_diff


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", help="commit to compare against (a hash, tag or branch; "
                        "required)")
    parser.add_argument("--worktree", type=Path, default=None, help="where its worktree is")
    parser.add_argument("--base-python", default=sys.executable,
                        help="interpreter of the base side (default: this one)")
    parser.add_argument("--rounds", type=int, default=5, help="rounds per side")
    parser.add_argument("--cycle-seconds", type=float, default=6.0,
                        help="plant time of the replayed control-cycle frames")
    parser.add_argument("--lockstep-seconds", type=float, default=4.0,
                        help="plant time of each lock-step round")
    parser.add_argument("--digest-seconds", type=float, default=3.0,
                        help="plant time of each frame-digest case")
    parser.add_argument("--no-digests", action="store_true", help="timing only")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        worker_main(args)
        return
    if args.base is None:
        parser.error("--base is required: the commit to compare against")
    base_root = ensure_worktree(args.base, args.worktree)
    sides = {"base": Worker(args.base_python, base_root, args),
             "head": Worker(sys.executable, ROOT, args)}
    cycle: dict[str, list[np.ndarray]] = {"base": [], "head": []}
    steps: dict[str, list[dict]] = {"base": [], "head": []}
    cycle_cpu: dict[str, list[float]] = {"base": [], "head": []}
    for r in range(args.rounds):
        order = ("base", "head") if r % 2 == 0 else ("head", "base")
        for side in order:
            res = sides[side].round()
            cycle[side].append(np.array(res["control_cycle"]))
            cycle_cpu[side].append(res["control_cycle_cpu_us"])
            steps[side].append(res["lockstep"])
            print(json.dumps({"name": "round", "round": r, "side": side,
                              "control_cycle_p50_us": round(float(np.median(cycle[side][-1])), 2),
                              "lockstep_p50_us": round(steps[side][-1]["p50_us"], 2),
                              "lockstep_realtime_factor":
                                  round(steps[side][-1]["realtime_factor"], 2)}), flush=True)
    for w in sides.values():
        w.close()

    base_rev = _git("-C", str(base_root), "rev-parse", "--short", "HEAD")
    head_rev = _git("rev-parse", "--short", "HEAD")
    dirty = bool(_git("status", "--porcelain", "--untracked-files=no"))
    common = {"base_rev": base_rev, "head_rev": head_rev + ("+dirty" if dirty else ""),
              "rounds": args.rounds}
    b, h = _stats(np.concatenate(cycle["base"])), _stats(np.concatenate(cycle["head"]))
    b["cpu_us"] = round(float(np.median(cycle_cpu["base"])), 2)
    h["cpu_us"] = round(float(np.median(cycle_cpu["head"])), 2)
    print(json.dumps({"name": "control_cycle", **common, "base_us": b, "head_us": h,
                      **_ratios(b, h)}), flush=True)
    per_step = {}
    for side in ("base", "head"):
        rows = steps[side]
        per_step[side] = {k: round(float(np.mean([row[k] for row in rows])), 2)
                          for k in ("p50_us", "p99_us", "mean_us", "cpu_us_per_step",
                                    "realtime_factor",
                                    "emulator_us_per_step", "controller_us_per_step",
                                    "bus_and_glue_us_per_step")}
    b, h = per_step["base"], per_step["head"]
    print(json.dumps({"name": "lockstep_500hz", **common, "base": b, "head": h,
                      "speedup_p50": round(b["p50_us"] / h["p50_us"], 3),
                      "speedup_mean": round(b["mean_us"] / h["mean_us"], 3),
                      "speedup_cpu": round(b["cpu_us_per_step"] / h["cpu_us_per_step"], 3),
                      "speedup_controller": round(b["controller_us_per_step"]
                                                  / h["controller_us_per_step"], 3),
                      "speedup_emulator": round(b["emulator_us_per_step"]
                                                / h["emulator_us_per_step"], 3),
                      "speedup_glue": round(b["bus_and_glue_us_per_step"]
                                            / h["bus_and_glue_us_per_step"], 3)}), flush=True)
    if args.no_digests:
        return
    with tempfile.TemporaryDirectory() as tmp:
        base_arrays, head_arrays = Path(tmp, "base"), Path(tmp, "head")
        base_arrays.mkdir()
        head_arrays.mkdir()
        base_d = {r["name"]: r for r in digests(args.base_python, base_root,
                                                args.digest_seconds, base_arrays)}
        head_d = {r["name"]: r for r in digests(sys.executable, ROOT, args.digest_seconds,
                                                head_arrays)}
        differ, ref_diff = digest_verdict(base_d, head_d, base_arrays, head_arrays)
    print(json.dumps({"name": "frame_digests", **common, "cases": len(base_d),
                      "frames": sum(r["frames"] for r in head_d.values()),
                      "identical": not differ, "differ": differ,
                      "new": sorted(head_d.keys() - base_d.keys()),
                      "reference_max_abs_diff": ref_diff}), flush=True)
    if differ:
        sys.exit(1)


if __name__ == "__main__":
    main()
