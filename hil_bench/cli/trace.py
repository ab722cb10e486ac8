"""``hil-bench trace summary|decode|plot|export TRACE``: inspect a recorded bus trace.

A file that cannot be read, a DBC that cannot be loaded, an output file in a folder that
does not exist, or a trace without a single frame is one line on stderr and exit 2.
The readers (numpy, cantools, matplotlib) are imported only once the arguments are
checked.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from can_protocol.argtypes import output_file

__all__ = ["add_subparser", "main"]


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("trace", nargs="+", help="trace file(s), read in the order given "
                   "(candump -l/-L or default format, .asc/.blf/.csv/.trc, .gz)")
    p.add_argument("--dbc", default=None, help="DBC file (default: can_protocol/sphere.dbc)")
    p.add_argument("--rotated", action="store_true",
                   help="also read the rotated parts of each file, oldest first")
    p.add_argument("--timestamps", choices=("auto", "zero", "delta"), default="auto",
                   help="relative candump stamps are -t z or -t d (default: auto)")


def add_subparser(subparsers: Any) -> None:
    parser = subparsers.add_parser("trace", help="summarise, decode or plot a CAN trace")
    sub = parser.add_subparsers(dest="trace_command", metavar="ACTION")
    sub.required = True
    s = sub.add_parser("summary", help="frames per ID, rates, gaps, E2E rejections, bus load")
    _add_common(s)
    s.add_argument("--json", action="store_true", help="print JSON instead of a table")
    s.add_argument("--no-e2e", action="store_true", help="do not check E2E protection")
    s.set_defaults(func=_do_summary)
    d = sub.add_parser("decode", help="every signal through the DBC, as CSV")
    _add_common(d)
    d.add_argument("--out", required=True, type=output_file,
                   help="CSV file to write (in a folder that exists)")
    d.add_argument("--key", metavar="FILE", default=None,
                   help="the bus's key file: an 'auth' column with each frame's "
                        "authentication status (ok, bad_mac, stale, unauthenticated, "
                        "pending) and its counts")
    d.set_defaults(func=_do_decode)
    p = sub.add_parser("plot", help="plot signals (Message.Signal or a unique Signal)")
    _add_common(p)
    p.add_argument("--signals", nargs="+", required=True, metavar="SIGNAL")
    p.add_argument("--out", required=True, type=output_file,
                   help="image file (.png, .svg, .pdf) in a folder that exists")
    p.add_argument("--title", default="")
    p.set_defaults(func=_do_plot)
    e = sub.add_parser("export", help="an MCAP file for Foxglove (docs/foxglove.md)")
    _add_common(e)
    e.add_argument("--mcap", required=True, metavar="OUT", type=output_file,
                   help="MCAP file to write, in a folder that exists")
    e.add_argument("--config", metavar="F",
                   help="scenario TOML of the run: node ids, drive family, the robot's sizes, "
                        "and the controller's estimate replayed from the trace")
    e.add_argument("--no-replay", dest="replay", action="store_false",
                   help="with --config, do not replay the trace for the estimate")
    e.set_defaults(func=_do_export)


def _paths(args: argparse.Namespace) -> list[Any]:
    """The files to read, in order: each trace, or with ``--rotated`` its parts."""
    from hil_bench.trace.readers import TraceFormatError, rotated_parts

    paths: list[Any] = []
    for name in args.trace:
        parts = rotated_parts(name) if args.rotated else [name]
        if not parts:
            raise TraceFormatError(f"no such trace file: {name} (nor rotated parts of it)")
        paths.extend(parts)
    return paths


def _load(args: argparse.Namespace) -> Any:
    from hil_bench.trace.readers import read_traces, require_frames

    trace = require_frames(read_traces(_paths(args), timestamps=args.timestamps))
    _warn(list(trace.issues))
    return trace


def _run(args: argparse.Namespace, action: Any, errors: tuple[type, ...] = ()) -> int:
    """``action(trace, db)`` on the loaded trace and DBC: an unreadable trace or DBC, an
    output that cannot be written and the action's own ``errors`` are one line, exit 2."""
    from can_protocol.argtypes import OutputPathError
    from hil_bench.trace.decode import DbcError, load_dbc
    from hil_bench.trace.readers import TraceFormatError

    try:
        trace = _load(args)
        return int(action(trace, load_dbc(args.dbc)))
    except (TraceFormatError, DbcError, OutputPathError, OSError, *errors) as exc:
        # a KeyError's text is its quoted argument: print the argument
        text = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"hil-bench trace: {text}", file=sys.stderr)
        return 2


def _do_summary(args: argparse.Namespace) -> int:
    from hil_bench.trace.summary import format_summary, protocol_e2e_checker, summarize

    def action(trace: Any, db: Any) -> int:
        check = None if args.no_e2e else protocol_e2e_checker()
        result = summarize(trace, db, e2e_check=check)
        print(json.dumps(result.to_dict(), indent=2) if args.json else format_summary(result))
        return 0

    return _run(args, action)


def _do_decode(args: argparse.Namespace) -> int:
    from can_protocol.secoc import KeyFileError, load_key_file
    from hil_bench.trace.auth_status import auth_statuses
    from hil_bench.trace.decode import decode_trace, write_csv

    def action(trace: Any, db: Any) -> int:
        auth = auth_statuses(trace, load_key_file(args.key)) if args.key else None
        rows = write_csv(trace, decode_trace(trace, db), args.out,
                         auth=auth.statuses if auth is not None else None)
        print(f"wrote {rows} decoded frames of {len(trace)} to {args.out}")
        if auth is not None:
            print(auth.summary())
        return 0

    return _run(args, action, (KeyFileError,))


def _do_plot(args: argparse.Namespace) -> int:
    from hil_bench.trace.decode import decode_trace
    from hil_bench.trace.plot import plot_signals

    def action(trace: Any, db: Any) -> int:
        path = plot_signals(decode_trace(trace, db), args.signals, args.out,
                            title=args.title or trace.source)
        print(f"wrote {path}")
        return 0

    # plot_signals: KeyError for a signal not in the trace, ValueError for no signals
    return _run(args, action, (KeyError, ValueError))


def _do_export(args: argparse.Namespace) -> int:
    from can_protocol.argtypes import OutputPathError
    from hil_bench.foxglove.export import export_mcap, load_setup, replayed_samples
    from hil_bench.trace.readers import TraceFormatError

    if args.dbc is not None:
        print("hil-bench trace export: error: --dbc is not used by export (the bus contract "
              "and the drive families' DBCs are built in)", file=sys.stderr)
        return 2
    issues: list[Any] = []
    try:
        setup = load_setup(args.config)
        if args.config and args.replay:     # the replay needs the trace in memory
            trace = _load(args)
            frames: Any = trace
            samples = replayed_samples(trace, args.config)
        else:
            frames, samples = _streamed(args, issues), None
        result = export_mcap(frames, args.mcap, setup=setup, samples=samples)
    except (TraceFormatError, OutputPathError, ValueError, KeyError, OSError,
            ImportError) as exc:
        print(f"hil-bench trace export: error: {exc}", file=sys.stderr)
        return 2
    _warn(issues)
    estimate = f", {result.samples} estimate samples" if result.samples else ""
    print(f"wrote {sum(result.messages.values())} messages on {len(result.messages)} channels "
          f"({result.frames} frames{estimate}) to {result.path}")
    return 0


def _streamed(args: argparse.Namespace, issues: list[Any]) -> Any:
    """The trace's frames as they are read (hil_bench.foxglove.stream), the first one
    read already: a trace without frames is an error before the file is written."""
    import itertools

    from can_protocol.tracefile import check_trace_file
    from hil_bench.foxglove.stream import stream_frames

    paths = _paths(args)
    for path in paths:      # missing, not gzip, no BLF header, over-long lines: one error
        check_trace_file(path)
    frames = stream_frames(paths, issues, timestamps=args.timestamps)
    first = next(frames, None)
    if first is None:
        more = f" ({len(issues)} unreadable lines)" if issues else ""
        raise ValueError(f"{', '.join(args.trace)}: no frames could be read{more}")
    return itertools.chain([first], frames)


def _warn(issues: list[Any]) -> None:
    for issue in issues[:20]:
        print(f"warning: {issue}", file=sys.stderr)
    if len(issues) > 20:
        print(f"warning: {len(issues) - 20} more unreadable lines", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    """``hil-bench trace ...`` on its own (same arguments)."""
    parser = argparse.ArgumentParser(prog="hil-bench")
    add_subparser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["trace", *(sys.argv[1:] if argv is None else argv)])
    return int(args.func(args))
