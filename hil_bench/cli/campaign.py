"""``hil-bench campaign --spec F --out DIR``: a robustness campaign on Dask, with its report."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from can_protocol.argtypes import number, output_dir

__all__ = ["add_subparser"]


def add_subparser(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "campaign", help="many closed-loop runs over drawn parameters, on Dask, with a report",
        description="Run the campaign of a spec (campaigns/quick.toml, campaigns/robot.toml, or "
                    "a shipped name: quick, robot) into DIR (Parquet per batch), then write "
                    "DIR/report.md, DIR/summary.json and PNG figures. --rerun I runs one index "
                    "alone and writes its figures.")
    p.add_argument("--spec", required=True, help="spec TOML file or shipped name")
    p.add_argument("--out", required=True, type=output_dir,
                   help="campaign folder (results, report)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=number(minimum=0, integer=True), default=2,
                       help="LocalCluster worker processes, 1 thread each (0: in this process; "
                            "default 2)")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="an existing Dask scheduler, e.g. tcp://host:8786")
    where.add_argument("--scheduler-file", metavar="FILE", help="a Dask scheduler file")
    p.add_argument("--resume", action="store_true", help="run only the indices not yet in DIR")
    p.add_argument("--mode", choices=("offline", "hil"),
                   help="override the spec's run mode (same draws)")
    p.add_argument("--without", action="append", default=[], metavar="KEY",
                   help="draw input KEY but do not apply it (e.g. fault), same draws")
    p.add_argument("--limit", type=number(minimum=1, integer=True), metavar="K",
                   help="only the first K draws")
    p.add_argument("--rerun", type=number(minimum=0, integer=True), metavar="INDEX",
                   help="run this index alone and write its figures into --out")
    p.add_argument("--report-only", action="store_true", help="only (re)write the report")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_do_campaign)


def _do_campaign(args: argparse.Namespace) -> int:
    from firmware_py.config.typed import ConfigError
    from hil_bench.campaign.spec import load_spec
    from hil_bench.campaign.store import StoreMismatch

    try:
        spec = load_spec(args.spec)
        if args.mode:
            spec = spec.with_mode(args.mode)
        for key in args.without:
            spec = spec.without(key)
        if args.limit is not None and args.limit < 1:
            raise ConfigError(f"--limit: must be >= 1, got {args.limit}")
        if args.rerun is not None:
            from hil_bench.campaign.rerun import rerun

            row = rerun(spec, args.rerun, args.out)
            print(json.dumps(row, indent=2, default=str))
            return 0
        if not args.report_only:
            from hil_bench.campaign.engine import run_campaign

            res = run_campaign(spec, args.out, workers=args.workers, scheduler=args.scheduler,
                               scheduler_file=args.scheduler_file, resume=args.resume,
                               limit=args.limit, progress=not args.no_progress)
            print(json.dumps(res.__dict__), file=sys.stderr)
            if res.interrupted:
                print(f"interrupted: {res.new} new runs stored; continue with --resume",
                      file=sys.stderr)
                return 130
        from hil_bench.campaign.report import write_report

        summary = write_report(spec, args.out)
    except (ConfigError, StoreMismatch, OSError, IndexError) as exc:
        print(f"hil-bench campaign: error: {exc}", file=sys.stderr)
        return 2
    for law, s in summary["laws"].items():
        lo, hi = s["ci95"]
        print(f"{law:12s} passed {s['passed']}/{s['n']} = {s['rate']:.3f} "
              f"[{lo:.3f}, {hi:.3f}] (95 % Clopper-Pearson)")
    print(f"report: {args.out}/report.md")
    return 0
