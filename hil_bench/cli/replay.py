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

from can_protocol.argtypes import number
from hil_bench.buses import add_bus_arguments

__all__ = ["add_subparser", "main", "drive_frames"]

def add_subparser(subparsers: Any) -> None:
    p = subparsers.add_parser("replay", help="replay a trace into a controller or onto a bus")
    p.add_argument("trace", help="trace file (any format hil-bench trace reads)")
    p.add_argument("--dbc", default=None, help="DBC file (default: can_protocol/sphere.dbc)")
    into = p.add_argument_group("into a fresh controller core")
    into.add_argument("--config", help="scenario TOML of the controller to replay into")
    into.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                      help="override a config field, e.g. law.gains.k=20 (repeatable)")
    into.add_argument("--compare", nargs="+", default=None, metavar="MESSAGE",
                      help="DBC messages to compare (default: the torque commands "
                           "TorqueCmd_M0 TorqueCmd_M1; with ODrive or moteus drives, "
                           "their command frames)")
    into.add_argument("--mode", choices=("auto", "lockstep", "realtime"), default="auto")
    into.add_argument("--ignore-e2e", action="store_true",
                      help="compare signals, not CRC/counter (recording started mid-run)")
    into.add_argument("--key", metavar="FILE", default=None,
                      help="the bus's key file of an authenticated trace: the replayed "
                           "controller verifies what it receives and secures what it sends "
                           "as the recorded one did (its trip from the trace's syncs)")
    into.add_argument("--json", action="store_true", help="print the result as JSON")
    bus = p.add_argument_group("onto a bus (like canplayer)")
    bus.add_argument("--to-bus", action="store_true", help="send the frames on a bus")
    add_bus_arguments(bus, default_interface="socketcan", default_channel="vcan0")
    bus.add_argument("--speed", type=number(minimum=0, exclusive_minimum=True), default=1.0,
                     help="time scale, > 0 (2 = twice as fast)")
    bus.add_argument("--loop", type=number(minimum=0, integer=True), default=1, metavar="N",
                     help="passes, 0 = forever")
    bus.add_argument("--gap-ms", type=number(minimum=0), default=1.0,
                     help="spacing when the trace has no timestamps or with --ignore-timestamps")
    bus.add_argument("--ignore-timestamps", action="store_true")
    bus.add_argument("--exclude-sender", nargs="+", default=[], metavar="NODE",
                     help="leave out the frames these DBC nodes send (e.g. Controller)")
    p.set_defaults(func=_do_replay)


def _fail(text: object) -> int:
    print(f"hil-bench replay: {text}", file=sys.stderr)
    return 2


def _do_replay(args: argparse.Namespace) -> int:
    from hil_bench.trace.decode import DbcError, load_dbc
    from hil_bench.trace.readers import TraceFormatError, read_trace, require_frames

    if bool(args.to_bus) == bool(args.config):
        return _fail("give exactly one of --config or --to-bus")
    try:
        trace = require_frames(read_trace(args.trace))
        db = load_dbc(args.dbc)
    except (TraceFormatError, DbcError) as exc:
        return _fail(exc)
    for issue in trace.issues[:20]:
        print(f"warning: {issue}", file=sys.stderr)
    if args.to_bus:
        return _to_bus(args, trace, db)
    return _into_controller(args, trace, db)


def _into_controller(args: argparse.Namespace, trace: Any, db: Any) -> int:
    import tempfile

    from can_protocol.secoc import FreshnessStateError, KeyFileError, load_key_file
    from hil_bench.trace.auth_status import replay_node
    from hil_bench.trace.controller import CoreUnavailable, load_core_factory
    from hil_bench.trace.replay import DEFAULT_COMPARE, replay_into_controller
    from hil_bench.trace.replay_report import format_replay

    try:
        auth = None
        if args.key:
            auth = replay_node(trace, load_key_file(args.key),
                               tempfile.mkdtemp(prefix="replay-freshness-"))
        core = load_core_factory(args.config, args.set, auth)()
        raw = drive_frames(core)
        compare = args.compare if args.compare is not None else (
            [] if raw else list(DEFAULT_COMPARE))
        result = replay_into_controller(trace, core, db=db, compare=compare,
                                        mode=args.mode, compare_e2e=not args.ignore_e2e,
                                        raw_compare=raw)
    except (CoreUnavailable, KeyError, ValueError, KeyFileError, FreshnessStateError) as exc:
        return _fail(exc.args[0] if isinstance(exc, KeyError) and exc.args else exc)
    if result.recorded == 0:
        # "0 compared" is not a verdict: say what was looked for and what was there
        every = list(result.per_message)
        names = ", ".join(every[:4]) + (f" and {len(every) - 4} more" if len(every) > 4 else "")
        return _fail(f"nothing to compare: {args.trace} has no frame of the compared "
                     f"messages ({names}) among its {len(trace)} frames, and the replayed "
                     f"controller sent {result.extra + result.cut_at_end} of them; was it "
                     f"recorded with this --config's drives and bus?")
    if args.key and getattr(core, "auth", None) is not None and not any(
            core.auth.node.synced(role) for role in ("Bench", "Imu", "MotorCtrl0")):
        print(f"hil-bench replay: no freshness sync of {args.trace} verifies under "
              f"{args.key}: the trace was recorded under another key (or without "
              "authentication)", file=sys.stderr)
    if args.json:
        out = dataclasses.asdict(result)
        out.update(bit_exact=result.bit_exact, speed=result.speed)
        print(json.dumps(out, indent=2, default=str))
    else:
        print(format_replay(result))
    return 0 if result.bit_exact else 1


def drive_frames(core: Any) -> tuple[Any, ...]:
    """The frames outside the DBC the controller sends to its drives, compared by
    replay: its drive family's command frames (``DriveFamily.command_frames``)."""
    from hil_bench.trace.replay import family_command_frames

    return family_command_frames(getattr(core, "config", None))


def _to_bus(args: argparse.Namespace, trace: Any, db: Any) -> int:
    import can

    from hil_bench.buses import BusSpecError, bus_error_text, make_bus
    from hil_bench.trace.player import play_to_bus

    excluded = {m.frame_id for m in db.messages
                if any(node in m.senders for node in args.exclude_sender)}
    try:
        bus = make_bus(args.interface, args.channel)
    except BusSpecError as exc:
        return _fail(exc)
    except (OSError, can.CanError) as exc:
        return _fail(bus_error_text(args.interface, args.channel, exc))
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
