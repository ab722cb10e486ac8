"""``hil-bench vm``: a kernel with vcan for a command (native vcan or the QEMU guest).

    hil-bench vm check                      # install/cache/check the guest's pieces
    hil-bench vm run -- candump -n 1 vcan0  # run a command with vcan0 up
    hil-bench vm run -i vcan0 -i vcan1 --out runs/x -- python3 my_test.py
"""

from __future__ import annotations

import argparse
import json
import sys

from can_protocol.argtypes import number, output_dir

__all__ = ["add_subparser"]


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("vm", help="run a command on a kernel with vcan (QEMU guest)")
    sub = parser.add_subparsers(dest="vm_command", metavar="ACTION")
    sub.required = True

    check = sub.add_parser("check", help="install, cache and check the guest's pieces")
    check.set_defaults(func=_do_check)

    run = sub.add_parser("run", help="run CMD with vcan interfaces up; exit with its status")
    run.add_argument("-i", "--interface", action="append", dest="interfaces",
                     help="vcan interface to bring up (repeatable; default vcan0)")
    run.add_argument("--backend", choices=("auto", "native", "qemu"), default=None,
                     help="default: $SPHERE_HIL_VCAN or auto (native when this kernel has vcan)")
    run.add_argument("--out", type=output_dir, default=None,
                     help="run directory; the command's $VMCAN_OUT is OUT/out")
    run.add_argument("--timeout", type=number(minimum=0, exclusive_minimum=True), default=540.0,
                     help="wall-clock limit [s], > 0")
    run.add_argument("argv", nargs=argparse.REMAINDER, help="-- CMD [ARG ...]")
    run.set_defaults(func=_do_run)


def _do_check(_args: argparse.Namespace) -> int:
    from hil_bench.vmcan import AssetsError, cache_dir, ensure_assets

    try:
        assets = ensure_assets()
    except AssetsError as exc:
        print(f"hil-bench vm: {exc}", file=sys.stderr)
        return 1
    print(json.dumps({
        "qemu": str(assets.qemu),
        "busybox": str(assets.busybox),
        "kernel": str(assets.kernel),
        "kernel_release": assets.kernel_release,
        "modules": [m.name for m in assets.modules],
        "cache": str(cache_dir()),
    }, indent=2))
    return 0


def _do_run(args: argparse.Namespace) -> int:
    from hil_bench.vmcan import AssetsError, VmError, run_with_vcan

    argv = args.argv[1:] if args.argv[:1] == ["--"] else args.argv
    if not argv:
        print("hil-bench vm run: no command given (hil-bench vm run -- CMD ...)", file=sys.stderr)
        return 2
    try:
        run = run_with_vcan(
            argv, interfaces=tuple(args.interfaces or ("vcan0",)), run_dir=args.out,
            backend=args.backend, timeout_s=args.timeout,
        )
    except (AssetsError, VmError) as exc:
        print(f"hil-bench vm: {exc}", file=sys.stderr)
        return 1
    sys.stdout.write(run.output)
    boot = "" if run.boot_s is None else f" boot {run.boot_s:.1f} s,"
    print(f"hil-bench vm: {run.backend},{boot} wall {run.wall_s:.1f} s, exit {run.returncode}, "
          f"files in {run.out_dir}", file=sys.stderr)
    return run.returncode
