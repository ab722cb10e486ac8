"""``hil-bench arm64``: an aarch64 Debian root under qemu-user, for cross-architecture checks.

    hil-bench arm64 check                   # build/cache the root, print what it runs
    hil-bench arm64 replay --out runs/a64   # demo trace recorded here, replayed there
    hil-bench arm64 replay --trace T --config F --out DIR
    hil-bench arm64 run --out DIR -- python -c "import platform; print(platform.machine())"
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from can_protocol.argtypes import input_file, output_dir

__all__ = ["add_subparser"]


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("arm64", help="aarch64 root under qemu-user: replay, run")
    sub = parser.add_subparsers(dest="arm64_command", metavar="ACTION")
    sub.required = True
    check = sub.add_parser("check", help="build (once, cached) and check the arm64 root")
    check.set_defaults(func=_do_check)
    replay = sub.add_parser("replay", help="replay a trace recorded here on aarch64")
    replay.add_argument("--trace", type=input_file,
                        help="trace (default: record the demo here)")
    replay.add_argument("--config", type=input_file, help="the trace's scenario TOML")
    replay.add_argument("--out", type=output_dir, default=Path("arm64_replay"),
                        help="folder for the trace, logs and verdict.json")
    replay.set_defaults(func=_do_replay)
    run = sub.add_parser("run", help="run CMD in the root (checkout at /src, OUT at /out)")
    run.add_argument("--out", type=output_dir, default=Path("arm64_out"))
    run.add_argument("argv", nargs=argparse.REMAINDER, help="-- CMD [ARG ...]")
    run.set_defaults(func=_do_run)


def _do_check(_args: argparse.Namespace) -> int:
    from hil_bench.arm64 import Arm64Error, cache_root, ensure_root, run_in_root

    try:
        root = ensure_root()
        done = run_in_root(["python", "-c", "import platform, numpy, numba, scipy; print("
                            "platform.machine(), numpy.__version__, numba.__version__, "
                            "scipy.__version__)"], cache_root() / "check-out")
    except Arm64Error as exc:
        print(f"hil-bench arm64: {exc}", file=sys.stderr)
        return 1
    print(json.dumps({"root": str(root.path), "python": root.python,
                      "inside": done.stdout.strip(), "rc": done.returncode}, indent=2))
    return done.returncode


def _do_replay(args: argparse.Namespace) -> int:
    from hil_bench.arm64 import Arm64Error
    from hil_bench.arm64.replay import cross_replay

    if (args.trace is None) != (args.config is None):
        print("hil-bench arm64 replay: give both --trace and --config, or neither",
              file=sys.stderr)
        return 2
    try:
        result = cross_replay(args.out, args.trace, args.config)
    except Arm64Error as exc:
        print(f"hil-bench arm64: {exc}", file=sys.stderr)
        return 1
    for name in ("host", "aarch64"):
        v = result[name]
        print(f"{name:8s} {'BIT-EXACT' if v.get('bit_exact') else 'DIFFERS'}: "
              f"{v.get('compared')} frames compared, {v.get('mismatched')} mismatched, "
              f"{v.get('missing')} missing, {v.get('extra')} extra"
              + (f"; first: {v['first']}" if v.get("first") else "")
              + (f"\n{v['error']}" if v.get("error") else ""))
    print(f"machines: host {result['host_machine']}, root {result['root_machine']}; "
          f"verdict in {args.out}/verdict.json")
    return 0 if result["same_bits"] else 1


def _do_run(args: argparse.Namespace) -> int:
    from hil_bench.arm64 import Arm64Error, run_in_root

    argv = args.argv[1:] if args.argv[:1] == ["--"] else args.argv
    if not argv:
        print("hil-bench arm64 run: give a command after --", file=sys.stderr)
        return 2
    try:
        done = run_in_root(argv, args.out)
    except Arm64Error as exc:
        print(f"hil-bench arm64: {exc}", file=sys.stderr)
        return 1
    sys.stdout.write(done.stdout)
    sys.stderr.write(done.stderr)
    return done.returncode
