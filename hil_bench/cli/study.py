"""``hil-bench study ball-paper --out DIR [--quick]``: parameter studies of the paper's laws
(docs/ball-paper-study.md)."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from can_protocol.argtypes import output_dir

__all__ = ["add_subparser", "main"]


def add_subparser(subparsers: Any) -> None:
    parser = subparsers.add_parser("study", help="parameter studies of the paper's laws")
    sub = parser.add_subparsers(dest="study_command", metavar="STUDY")
    sub.required = True
    b = sub.add_parser("ball-paper", help="ball law of Figs 5-6: inertia sweep, wind-up, "
                       "pendulum zero dynamics (JSON + PNG figures)")
    b.add_argument("--out", required=True, type=output_dir, help="output folder")
    b.add_argument("--quick", action="store_true", help="3 s runs on a reduced grid")
    b.set_defaults(func=_do_ball_paper)


def _print_row(row: dict[str, Any]) -> None:
    end = "completed" if row["completed"] else f"failed at {row['t_end_s']:.3f} s"
    print(f"{row['label']}: {end}", file=sys.stderr, flush=True)


def _do_ball_paper(args: argparse.Namespace) -> int:
    from hil_bench.studies import ball_paper

    res = ball_paper.write_study(args.out, quick=args.quick, progress=_print_row)
    print(json.dumps({"out": str(args.out), "reproducing_figs_5_6": res["reproducing"]}))
    return 0


def main(argv: list[str] | None = None) -> int:
    """``hil-bench study ...`` on its own."""
    parser = argparse.ArgumentParser(prog="hil-bench study")
    add_subparser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["study", *(argv if argv is not None else sys.argv[1:])])
    return int(args.func(args) or 0)
