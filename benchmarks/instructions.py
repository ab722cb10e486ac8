"""Instructions executed per control period and per lock-step step, this checkout against
another commit, counted by valgrind's callgrind (JSON lines).

What it measures: the same two cases as ``compare_commits.py`` (bench_runtime's
``control_cycle_run`` and ``lockstep_row``), as a count of machine instructions instead of
a duration:

- ``control_cycle``: the frames the controller received in a lock-step HIL run of the demo
  (``bench_runtime.controller_frames``, recorded once by this checkout and pickled) replayed
  into a fresh core by ``bench_runtime.control_cycle_run``, in both checkouts' workers;
- ``lockstep_500hz``: ``run_hil(scenario_with({}), duration_s=..., noise=True)``, the demo
  in lock-step, as ``bench_runtime.lockstep_row`` runs it.

How: each measured process runs under ``valgrind --tool=callgrind --cache-sim=no`` and
the total ``Ir`` (instructions executed) is read from the callgrind output file. Start-up
(interpreter, imports, numba's cache loading, reading the frames) costs billions of
instructions and must not be counted. ``--toggle-collect`` would need a function callgrind
sees at the boundary, and CPython offers none that marks "the measured part starts here".
So two things together:

1. the worker starts with instrumentation off (``--instr-atstart=no``: start-up also runs
   about 5x faster than instrumented), imports everything, runs the case once briefly (numba
   loads a cached kernel at its first call), prints ``{"ready": pid}`` and waits for a line
   on stdin; the driver switches instrumentation on (``callgrind_control --instr=on pid``,
   through valgrind's gdbserver, which needs ptrace), sends the line, reads the result
   line, switches it off and lets the worker leave by ``os._exit`` (no finalization);
2. what is still inside that window besides the periods (the fresh core's construction,
   ``run_hil``'s set-up, the result line) is taken out by a difference: each case runs in
   two processes, one for ``N`` periods (or steps) and one for ``2N``, all else alike (the
   same frames file, options of the same length), and ``(I(2N) - I(N)) / (count(2N) -
   count(N))`` is the cost of one of the periods ``N+1 .. 2N`` (for the lock-step the
   counts are the steps the run reports, the pre-roll until armed included in both).

The ``2N`` run is made twice (``*_repeat``) to show how well a count repeats: the same
binary, inputs and environment give the same count up to what varies from process to
process (``PYTHONHASHSEED=0`` pins string hashing; ``run_hil`` still names its bus channel
by a random uuid), which was 1e-5 to 1.6e-4 of the per-period figure in the run of
docs/runtime.md. ``--instrument-all`` instruments from the start (slower; no ptrace
needed), the difference alone then taking start-up out.

The base commit is checked out in a git worktree (``compare_commits.ensure_worktree``) and
run by this interpreter with that worktree first on ``PYTHONPATH``
(``compare_commits._env``); the worker checks that it imported the project from there. It
uses this checkout's ``bench_runtime.py``, as compare_commits' workers do.

numba: valgrind runs JIT code but does not run AVX-512, and it shows the program a CPU
without it (here ``haswell`` where the host is ``skylake-avx512``), so the kernels cached
for the host would not be taken and would be compiled under valgrind (slowly, and counted).
The script therefore asks valgrind's CPU once for its name and features and pins
``NUMBA_CPU_NAME`` / ``NUMBA_CPU_FEATURES`` to them for every run, then runs each side once
natively (short) to fill that target's kernel cache before counting. The kernels counted
are therefore those compiled for valgrind's CPU, the same on both sides.

What it does not measure: time. An instruction count weighs neither cache misses nor
branch mispredictions nor memory stalls, and an AVX2 instruction counts as much as a
scalar one; numpy's BLAS (OpenBLAS, which picks its kernel at run time) picks the kernel
for the CPU valgrind shows, not the host's AVX-512 one, and numba's kernels are compiled
for that CPU too. The ratio is therefore a repeatable complement to compare_commits'
wall-clock and CPU-time ratios on a noisy machine, not a replacement for them.

Output, one JSON line each: per case and side the two counts and their difference per
period/step, the repeat, then per case ``ratio`` = base / head instructions per period or
step (above 1: this checkout executes fewer). It is slow: 12 valgrind runs (2 sides x
2 cases x 3), each 40-160 s here for N = 1000 (start-up, uninstrumented, about 35 s of it;
the counted part about 50x native), plus the native warm-ups: 18 minutes in all on this
2-core machine, the base's first warm-up compiling its kernels for valgrind's CPU.

Usage: ``python benchmarks/instructions.py --base COMMIT [--worktree DIR] [--periods N]
[--steps N]``. Exit status 2 if valgrind is missing.
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from compare_commits import _env, _git, ensure_worktree  # noqa: E402

ROOT = HERE.parent
CASES = ("control_cycle", "lockstep_500hz")

_CPU_PROBE = ("import llvmlite.binding as b; "
              "print(b.get_host_cpu_name()); print(b.get_host_cpu_features().flatten())")


def callgrind_totals(text: str) -> dict[str, int]:
    """The event totals of a callgrind output file's text, by event name (``Ir`` ...): the
    ``totals:`` line, else the ``summary:`` line, against the ``events:`` line."""
    events: list[str] | None = None
    found: dict[str, list[int]] = {}
    for line in text.splitlines():
        key, _, rest = line.partition(":")
        if key == "events":
            events = rest.split()
        elif key in ("totals", "summary"):
            found[key] = [int(v) for v in rest.split()]
    if events is None:
        raise ValueError("no 'events:' line in the callgrind output")
    values = found.get("totals", found.get("summary"))
    if values is None:
        raise ValueError("no 'totals:' or 'summary:' line in the callgrind output")
    if len(values) > len(events):
        raise ValueError(f"{len(values)} totals for {len(events)} events")
    # trailing zero counts may be left out
    return {name: (values[i] if i < len(values) else 0) for i, name in enumerate(events)}


def per_unit(total_n: int, count_n: int, total_2n: int, count_2n: int) -> float:
    """Instructions per period (step) from two runs of ``count_n`` and ``count_2n`` of them:
    (I(2N) - I(N)) / (count(2N) - count(N)), what is alike in both runs cancelling."""
    if count_2n <= count_n:
        raise ValueError(f"the longer run has {count_2n} units, the shorter {count_n}")
    if total_2n <= total_n:
        raise ValueError(f"the longer run executed {total_2n} instructions, "
                         f"the shorter {total_n}")
    return (total_2n - total_n) / (count_2n - count_n)


# --- the worker (one process per count, under callgrind or natively) ---------------------

def _check_root() -> Path:
    import firmware_py

    where = Path(firmware_py.__file__).resolve().parent.parent
    expect = os.environ.get("SPHERE_HIL_EXPECT_ROOT")
    if expect and where != Path(expect).resolve():
        raise SystemExit(f"imported the project from {where}, expected {expect}")
    return where


def _step_id() -> int:
    import can_protocol as cp
    from hil_bench.hil.setup import scenario_with

    bus = getattr(scenario_with({}).controller, "bus", None) or cp.BusConfig()
    return cp.frame_id(bus, cp.Function.STEP, bus.bench)


def worker_main(case: str, count: int, frames_path: Path | None) -> None:
    """Run ``case`` for ``count`` periods (steps) between two lines on stdin and print
    what ran as one JSON line; then wait for a last line and leave without finalizing.

    Before the line ``{"ready": pid}`` the worker imports everything and runs the case
    once briefly (numba loads a cached kernel at its first call): the driver switches
    callgrind's instrumentation on while the worker waits for a line on stdin, and off
    while it waits for the next one, after the result line."""
    where = _check_root()
    import bench_runtime as br

    from hil_bench.hil.run import run_hil
    from hil_bench.hil.setup import scenario_with

    if case == "control_cycle":
        with open(frames_path, "rb") as fh:
            frames = pickle.load(fh)
        step_id = _step_id()
        cuts = [i + 1 for i, m in enumerate(frames) if m.arbitration_id == step_id]
        if len(cuts) < count:
            raise SystemExit(f"the frames hold {len(cuts)} periods, {count} asked for")
        br.control_cycle_run(frames[:cuts[min(count, 50) - 1]])
        frames = frames[:cuts[count - 1]]
    else:
        scenario = scenario_with({})
        rate = scenario.runtime.rate_hz
        run_hil(scenario, duration_s=min(count, 50) / rate, noise=True)
    print(json.dumps({"ready": os.getpid()}), flush=True)
    sys.stdin.readline()
    if case == "control_cycle":
        br.control_cycle_run(frames)
        done = {"periods": count, "frames": len(frames),
                "frame_type": type(frames[0]).__module__ + "." + type(frames[0]).__name__}
    else:
        scenario = scenario_with({})
        res = run_hil(scenario, duration_s=count / rate, noise=True)
        done = {"steps": int(len(res.step_wall_s)), "simulated_s": float(res.t[-1])}
    print(json.dumps({"case": case, "count": count, "root": str(where), **done}), flush=True)
    sys.stdin.readline()
    # no interpreter finalization: it would be counted if the driver could not switch off
    os._exit(0)


# --- the driver ---------------------------------------------------------------------------

def valgrind_cpu(valgrind: str) -> tuple[str, str]:
    """The CPU name and feature string LLVM sees under valgrind."""
    out = subprocess.run([valgrind, "--tool=none", "-q", sys.executable, "-c", _CPU_PROBE],
                         check=True, capture_output=True, text=True).stdout.split()
    return out[0], out[1]


def _ptrace_scope() -> str:
    try:
        return "kernel.yama.ptrace_scope = " + Path(
            "/proc/sys/kernel/yama/ptrace_scope").read_text().strip()
    except OSError:
        return "no Yama ptrace restriction"


def _worker_cmd(case: str, count: int, frames: Path) -> list[str]:
    # the same options in every run, the count printed to a fixed width: the argument
    # strings' length is part of the process's start-up
    return [sys.executable, str(Path(__file__).resolve()), "--worker", case,
            "--count", f"{count:08d}", "--frames", str(frames)]


def run_worker(root: Path, env: dict[str, str], cmd: list[str],
               valgrind: list[str] | None = None, switch_on: str | None = None
               ) -> tuple[dict, int | None, float]:
    """One worker run (under ``valgrind`` if given; ``switch_on``: the callgrind_control
    that switches its instrumentation on once the worker is ready): its JSON line, the
    instructions callgrind counted (None natively) and the wall time [s]."""
    with tempfile.TemporaryDirectory() as tmp:
        out_file = Path(tmp, "callgrind.out")
        full = cmd if valgrind is None else [*valgrind,
                                             f"--callgrind-out-file={out_file}", *cmd]
        t0 = time.perf_counter()
        with tempfile.TemporaryFile("w+") as err:
            proc = subprocess.Popen(full, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                    stderr=err, text=True, env=env, cwd=str(root))

            def fail(why: str) -> SystemExit:
                proc.kill()
                proc.wait()
                err.seek(0)
                return SystemExit(f"{why}: {' '.join(full)}\n{err.read()[-3000:]}")

            ready = proc.stdout.readline()
            if not ready.startswith('{"ready"'):
                raise fail(f"the worker did not get ready ({ready.strip()!r})")
            pid = str(json.loads(ready)["ready"])

            def switch(state: str) -> None:
                if switch_on is None:
                    return
                try:
                    sw = subprocess.run([switch_on, f"--instr={state}", pid],
                                        capture_output=True, text=True, timeout=120)
                    said = f"{sw.stdout.strip()} {sw.stderr.strip()}"
                    ok = sw.returncode == 0 and "OK" in sw.stdout
                except subprocess.TimeoutExpired:
                    said, ok = "no answer in 120 s", False
                if not ok:
                    raise fail(f"callgrind_control could not switch the instrumentation "
                               f"{state} ({said}; it reaches a waiting process by ptrace: "
                               f"{_ptrace_scope()}; else try --instrument-all)")

            switch("on")
            proc.stdin.write("go\n")
            proc.stdin.flush()
            line = proc.stdout.readline()
            if not line.startswith('{"case"'):
                raise fail(f"the worker failed ({line.strip()!r})")
            switch("off")
            proc.communicate("exit\n")
            if proc.returncode != 0:
                raise fail(f"the worker failed ({proc.returncode})")
        wall = time.perf_counter() - t0
        row = json.loads(line)
        instr = None if valgrind is None else callgrind_totals(out_file.read_text())["Ir"]
    if Path(row["root"]).resolve() != root.resolve():
        raise SystemExit(f"the worker imported the project from {row['root']}, not {root}")
    return row, instr, wall


def _units(row: dict) -> int:
    return row["periods"] if row["case"] == "control_cycle" else row["steps"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", help="commit to compare against (a hash, tag or branch; "
                        "required)")
    parser.add_argument("--worktree", type=Path, default=None, help="where its worktree is")
    parser.add_argument("--periods", type=int, default=1000,
                        help="N: control periods of the shorter replay (the longer: 2N)")
    parser.add_argument("--steps", type=int, default=1000,
                        help="N: lock-step steps of plant time of the shorter run (longer: 2N)")
    parser.add_argument("--cases", nargs="+", choices=CASES, default=list(CASES),
                        help="which cases to count (default both)")
    parser.add_argument("--instrument-all", action="store_true",
                        help="instrument from the start (slow; needs no callgrind_control)")
    parser.add_argument("--worker", choices=CASES, help=argparse.SUPPRESS)
    parser.add_argument("--count", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--frames", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        worker_main(args.worker, args.count, args.frames)
        return
    if args.base is None:
        parser.error("--base is required: the commit to compare against")
    if args.periods < 1 or args.steps < 1:
        parser.error("--periods and --steps must be at least 1")
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        print("instructions.py: valgrind is not installed (apt-get install valgrind): "
              "nothing measured", file=sys.stderr)
        sys.exit(2)

    t_start = time.perf_counter()
    base_root = ensure_worktree(args.base, args.worktree)
    cpu_name, cpu_features = valgrind_cpu(valgrind)
    pinned = {"PYTHONHASHSEED": "0", "NUMBA_CPU_NAME": cpu_name,
              "NUMBA_CPU_FEATURES": cpu_features}
    roots = {"base": base_root, "head": ROOT}
    envs = {side: {**_env(root), **pinned} for side, root in roots.items()}
    callgrind = [valgrind, "--tool=callgrind", "--cache-sim=no", "-q",
                 f"--instr-atstart={'yes' if args.instrument_all else 'no'}"]
    switch_on = None
    if not args.instrument_all:
        switch_on = shutil.which("callgrind_control")
        if switch_on is None:
            print("instructions.py: callgrind_control (valgrind's) is missing: run with "
                  "--instrument-all", file=sys.stderr)
            sys.exit(2)
    counts = {"control_cycle": args.periods, "lockstep_500hz": args.steps}
    base_rev = _git("-C", str(base_root), "rev-parse", "--short", "HEAD")
    head_rev = _git("rev-parse", "--short", "HEAD")
    dirty = bool(_git("status", "--porcelain", "--untracked-files=no"))
    common = {"base_rev": base_rev, "head_rev": head_rev + ("+dirty" if dirty else ""),
              "valgrind_cpu": cpu_name}

    with tempfile.TemporaryDirectory() as tmp:
        frames_path = Path(tmp, "frames.pkl")
        sys.path.insert(0, str(ROOT))
        import bench_runtime as br

        from hil_bench.hil.setup import scenario_with

        rate = scenario_with({}).runtime.rate_hz
        # 2N periods and a margin for the pre-roll until armed
        frames = br.controller_frames(2 * args.periods / rate + 1.0)
        with open(frames_path, "wb") as fh:
            pickle.dump(frames, fh, protocol=pickle.HIGHEST_PROTOCOL)
        print(json.dumps({"name": "setup", **common, "frames": len(frames),
                          "valgrind_cpu_features": cpu_features.count("+"),
                          "seconds": round(time.perf_counter() - t_start, 1)}), flush=True)
        # warm both sides' kernel caches for the pinned CPU, natively (and check that both
        # read the frames file)
        for side, root in roots.items():
            for case in args.cases:
                row, _, wall = run_worker(root, envs[side], _worker_cmd(case, 50, frames_path))
                print(json.dumps({"name": "warm_up", "side": side, "case": case,
                                  "seconds": round(wall, 1), **row}), flush=True)
        results: dict[str, dict[str, float]] = {c: {} for c in args.cases}
        for case in args.cases:
            n = counts[case]
            for side, root in roots.items():
                runs = {}
                for label, k in (("n", n), ("2n", 2 * n), ("2n_repeat", 2 * n)):
                    row, instr, wall = run_worker(root, envs[side],
                                                  _worker_cmd(case, k, frames_path), callgrind,
                                                  switch_on)
                    runs[label] = (row, instr, wall)
                (rn, i_n, _), (r2, i_2, _), (_, i_rep, _) = (runs["n"], runs["2n"],
                                                             runs["2n_repeat"])
                value = per_unit(i_n, _units(rn), i_2, _units(r2))
                again = per_unit(i_n, _units(rn), i_rep, _units(r2))
                results[case][side] = value
                print(json.dumps({
                    "name": case, "side": side, **common,
                    "units": "periods" if case == "control_cycle" else "steps",
                    "count_n": _units(rn), "count_2n": _units(r2),
                    "instructions_n": i_n, "instructions_2n": i_2,
                    "instructions_2n_repeat": i_rep,
                    "instructions_per_unit": round(value),
                    "instructions_per_unit_repeat": round(again),
                    "repeat_rel_diff_total": round(abs(i_rep - i_2) / i_2, 9),
                    "repeat_rel_diff_per_unit": round(abs(again - value) / value, 6),
                    "valgrind_seconds": [round(r[2], 1) for r in runs.values()]}), flush=True)
            print(json.dumps({"name": case + "_ratio", **common,
                              "base_instructions": round(results[case]["base"]),
                              "head_instructions": round(results[case]["head"]),
                              "ratio": round(results[case]["base"] / results[case]["head"], 3)}),
                  flush=True)
    print(json.dumps({"name": "total", "seconds": round(time.perf_counter() - t_start, 1)}),
          flush=True)


if __name__ == "__main__":
    main()
