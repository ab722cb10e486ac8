"""``hil-bench replay TRACE``: into a fresh controller (``--config``) or onto a bus.

Into a controller (exit 0 if bit-exact, 1 if it diverged)::

    hil-bench replay run/trace.log --config hil_bench/scenarios/hoop_paper.toml
    hil-bench replay run/trace.log --config F --set law.gains.k=20 --json

Onto a bus with the recorded timing, like canplayer::

    hil-bench replay run/trace.log --to-bus --interface socketcan --channel vcan0 \\
        --speed 2 --loop 0 --exclude-sender Controller
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from typing import Any

from hil_bench.buses import add_bus_arguments, make_bus
from hil_bench.trace.controller import CoreUnavailable, load_core_factory
from hil_bench.trace.decode import load_dbc
from hil_bench.trace.player import play_to_bus
from hil_bench.trace.readers import TraceFormatError, read_trace
from hil_bench.trace.replay import DEFAULT_COMPARE, replay_into_controller
from hil_bench.trace.replay_report import format_replay

__all__ = ["add_subparser", "main"]


def add_subparser(subparsers: Any) -> None:
    p = subparsers.add_parser("replay", help="replay a trace into a controller or onto a bus")
    p.add_argument("trace", help="trace file (any format hil-bench trace reads)")
    p.add_argument("--dbc", default=None, help="DBC file (default: can_protocol/sphere.dbc)")
    into = p.add_argument_group("into a fresh controller core")
    into.add_argument("--config", help="scenario TOML of the controller to replay into")
    into.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                      help="override a config field, e.g. law.gains.k=20 (repeatable)")
    into.add_argument("--compare", nargs="+", default=None, metavar="MESSAGE",
                      help=f"messages to compare (default: {' '.join(DEFAULT_COMPARE)}; "
                           f"with moteus drives their command frames)")
    into.add_argument("--mode", choices=("auto", "lockstep", "realtime"), default="auto")
    into.add_argument("--ignore-e2e", action="store_true",
                      help="compare signals, not CRC/counter (recording started mid-run)")
    into.add_argument("--json", action="store_true", help="print the result as JSON")
    bus = p.add_argument_group("onto a bus (like canplayer)")
    bus.add_argument("--to-bus", action="store_true", help="send the frames on a bus")
    add_bus_arguments(bus, default_interface="socketcan", default_channel="vcan0")
    bus.add_argument("--speed", type=float, default=1.0, help="time scale (2 = twice as fast)")
    bus.add_argument("--loop", type=int, default=1, metavar="N", help="passes, 0 = forever")
    bus.add_argument("--gap-ms", type=float, default=1.0,
                     help="spacing when the trace has no timestamps or with --ignore-timestamps")
    bus.add_argument("--ignore-timestamps", action="store_true")
    bus.add_argument("--exclude-sender", nargs="+", default=[], metavar="NODE",
                     help="leave out the frames these DBC nodes send (e.g. Controller)")
    p.set_defaults(func=_do_replay)


def _do_replay(args: argparse.Namespace) -> int:
    if bool(args.to_bus) == bool(args.config):
        print("hil-bench replay: give exactly one of --config or --to-bus", file=sys.stderr)
        return 2
    try:
        trace = read_trace(args.trace)
    except TraceFormatError as exc:
        print(f"hil-bench replay: {exc}", file=sys.stderr)
        return 2
    for issue in trace.issues[:20]:
        print(f"warning: {issue}", file=sys.stderr)
    db = load_dbc(args.dbc)
    if args.to_bus:
        return _to_bus(args, trace, db)
    try:
        core = load_core_factory(args.config, args.set)()
        raw = drive_frames(core)
        compare = args.compare if args.compare is not None else (
            [] if raw else list(DEFAULT_COMPARE))
        result = replay_into_controller(trace, core, db=db, compare=compare,
                                        mode=args.mode, compare_e2e=not args.ignore_e2e,
                                        raw_compare=raw)
    except (CoreUnavailable, KeyError, ValueError) as exc:
        print(f"hil-bench replay: {exc}", file=sys.stderr)
        return 2
    if args.json:
        out = dataclasses.asdict(result)
        out.update(bit_exact=result.bit_exact, speed=result.speed)
        print(json.dumps(out, indent=2, default=str))
    else:
        print(format_replay(result))
    return 0 if result.bit_exact else 1


def drive_frames(core: Any) -> dict[str, int]:
    """The frames outside the DBC the controller sends to its drives, compared by
    replay: the command frames of moteus servos (name -> 29-bit id); none otherwise."""
    drives = getattr(getattr(core, "config", None), "drives", None)
    if drives is None or drives.kind != "moteus":
        return {}
    import can_protocol.moteus as mo
    return {f"moteus_{j.node}": mo.arbitration_id(j.node, drives.host_id, reply=True,
                                                  prefix=j.can_prefix)
            for j in drives.joints}


def _to_bus(args: argparse.Namespace, trace: Any, db: Any) -> int:
    excluded = {m.frame_id for m in db.messages
                if any(node in m.senders for node in args.exclude_sender)}
    bus = make_bus(args.interface, args.channel)
    try:
        stats = play_to_bus(trace, bus, speed=args.speed, loops=args.loop,
                            gap_s=args.gap_ms * 1e-3, ignore_timestamps=args.ignore_timestamps,
                            exclude_ids=excluded)
    except KeyboardInterrupt:
        return 130
    finally:
        bus.shutdown()
    print(json.dumps({"sent": stats.sent, "failed": stats.failed, "loops": stats.loops,
                      "late_max_ms": stats.late_max_s * 1e3, "wall_s": stats.wall_s}))
    return 0 if stats.failed == 0 else 1


def main(argv: list[str] | None = None) -> int:
    """``hil-bench replay ...`` on its own (same arguments)."""
    parser = argparse.ArgumentParser(prog="hil-bench")
    add_subparser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["replay", *(sys.argv[1:] if argv is None else argv)])
    return int(args.func(args))
