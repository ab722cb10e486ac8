"""``can-protocol dbc``: write the DBC of the contract for other node ids or layout."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from can_protocol.dbc import render_dbc
from can_protocol.odrive import render_odrive_dbc
from can_protocol.outputs import output_file_argument
from can_protocol.subcommands.bus_args import add_bus_arguments, bus_config


def _do_dbc(args: argparse.Namespace) -> int:
    try:
        if args.odrive is not None:
            text = render_odrive_dbc(args.odrive, args.firmware)
        else:
            text = render_dbc(bus_config(args))
    except ValueError as exc:
        print(f"can-protocol dbc: error: {exc}", file=sys.stderr)
        return 2
    if args.output is None:
        sys.stdout.write(text)
    else:
        Path(args.output).write_text(text)
    return 0


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``dbc``."""
    parser = subparsers.add_parser("dbc", help="DBC of the contract for given node ids")
    add_bus_arguments(parser)
    parser.add_argument("--odrive", type=int, nargs="+", metavar="NODE", default=None,
                        help="instead: the ODrive CANSimple DBC for these drive node ids")
    parser.add_argument("--firmware", choices=("0.6", "0.5"), default="0.6",
                        help="ODrive firmware line (with --odrive)")
    parser.add_argument("-o", "--output", default=None, type=output_file_argument,
                        help="file to write (default stdout; its folder must exist)")
    parser.set_defaults(func=_do_dbc)
