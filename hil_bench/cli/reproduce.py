"""``hil-bench reproduce --out DIR [--quick] [--only KEYS]``: the paper's scenarios, reproduced."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from can_protocol.argtypes import output_dir

__all__ = ["add_subparser"]


def add_subparser(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "reproduce", help="run every scenario adaptive and non-adaptive; metrics, figures, report",
        description="Run the reproduction scenarios (hoop, hoop_sampled, hoop_robot, ball_paper, "
                    "ball_sampled, ball_robot) with the adaptive law and its non-adaptive "
                    "baseline; write DIR/metrics.json, PNG figures and DIR/report.md.")
    p.add_argument("--out", required=True, type=output_dir, help="output directory")
    p.add_argument("--quick", action="store_true", help="shorten every run (smoke test)")
    p.add_argument("--only", default=None,
                   help="comma-separated scenario keys (default: all)")
    p.add_argument("--no-studies", action="store_true",
                   help="skip the sampling-rate study and the hoop ablation")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_do_reproduce)


def _do_reproduce(args: argparse.Namespace) -> int:
    # imported here, not at module level: hil-bench builds every subcommand's parser at start,
    # and the reproduction pulls in matplotlib and the numba kernels
    from hil_bench.reproduce import reproduce

    only = [k.strip() for k in args.only.split(",") if k.strip()] if args.only else None
    try:
        metrics = reproduce(args.out, quick=args.quick, only=only,
                            with_studies=False if args.no_studies else None,
                            progress=not args.no_progress)
    except ValueError as exc:
        print(f"hil-bench reproduce: {exc}", file=sys.stderr)
        return 2
    for key, m in metrics.items():
        a, n = m["adaptive"], m["nonadaptive"]
        print(f"{key:13s} adaptive: {a['reason']:<40.40s} nonadaptive: {n['reason']:<40.40s}")
    print(f"report: {args.out}/report.md")
    return 0
