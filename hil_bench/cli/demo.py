"""``hil-bench demo``: controller + emulator over python-can's virtual bus, one command."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from can_protocol.argtypes import input_file, number, output_dir, output_file

__all__ = ["add_subparser"]


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "demo", help="closed loop over a virtual CAN bus, with a report folder",
        description="Run the controller and the plant emulator in one process on python-can's "
                    "virtual bus (lock-step: deterministic and faster than real time) and write "
                    "metrics.json, PNG figures and the bus trace.")
    p.add_argument("--config",
                   help="scenario TOML file (default: the shipped hil_demo.toml)")
    p.add_argument("--out", default="hil_demo", type=output_dir,
                   help="report folder (default hil_demo)")
    p.add_argument("--realtime", action="store_true", help="run on the wall clock instead")
    p.add_argument("--no-noise", dest="noise", action="store_false", help="ideal sensors")
    p.add_argument("--duration", type=number(minimum=0, exclusive_minimum=True), metavar="S",
                   help="plant time to run, > 0")
    p.add_argument("--seed", type=int, default=1, help="sensor noise seed (default 1)")
    p.add_argument("--no-auth", dest="auth", action="store_false",
                   help="frames without authentication (default: every node authenticates "
                        "its frames under a throwaway key written to OUT/auth/)")
    p.add_argument("--operator", metavar="FILE", type=input_file,
                   help="operator script (CSV t,kind,x,y[,speed]; kind velocity, target or "
                        "stop) sent as Setpoint/TargetPoint frames; needs a [reference] kind = "
                        "\"setpoint\" scenario such as hil_bench/scenarios/teleop.toml")
    p.add_argument("--foxglove", nargs="?", const="127.0.0.1:8765", metavar="HOST:PORT",
                   help="with --realtime, serve the bus live to Foxglove over WebSocket while "
                        "the run lasts (default 127.0.0.1:8765; docs/foxglove.md)")
    p.add_argument("--dump-config", metavar="FILE", type=output_file,
                   help="write the default demo scenario to FILE and exit")
    p.set_defaults(func=_do_demo)


def _do_demo(args: argparse.Namespace) -> int:
    # imported here: every subcommand's parser is built at start, and the demo pulls in
    # the controller, the plant and matplotlib
    from firmware_py.config.typed import ConfigError
    from hil_bench.hil.demo import run_demo
    from hil_bench.hil.setup import DEFAULT_SCENARIO_TOML
    from hil_bench.scenario import load_scenario

    if args.dump_config:
        Path(args.dump_config).write_text(DEFAULT_SCENARIO_TOML.lstrip())
        return 0
    if args.foxglove and args.realtime:
        print(f"hil-bench demo: serving the bus on ws://{args.foxglove} while the run lasts",
              file=sys.stderr, flush=True)
    try:
        scenario = load_scenario(args.config) if args.config else None
        m = run_demo(args.out, scenario, realtime=args.realtime, noise=args.noise,
                     duration_s=args.duration, seed=args.seed, operator=args.operator,
                     foxglove=args.foxglove, auth=args.auth)
    except (ConfigError, OSError) as exc:
        print(f"hil-bench demo: error: {exc}", file=sys.stderr)
        return 2
    keys = ("scenario", "law", "mode", "duration_s", "completed", "fault_reason", "rms_e_tail",
            "max_abs_e_tail", "max_abs_tau", "realtime_factor", "max_position_deviation_from_sim",
            "rms_e_tail_ratio_vs_native", "operator", "foxglove", "auth")
    print(json.dumps({k: m.get(k) for k in keys}, indent=2))
    print(f"report written to {args.out}/", file=sys.stderr)
    return 0 if m["completed"] else 1
