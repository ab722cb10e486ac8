"""``can-protocol ids``: the arbitration ids of the contract for some node ids (JSON lines)."""

from __future__ import annotations

import argparse
import json
import sys

from can_protocol.ids import data_id, id_table, priority_violations
from can_protocol.subcommands.bus_args import add_bus_arguments, bus_config


def _do_ids(args: argparse.Namespace) -> int:
    try:
        config = bus_config(args)
    except ValueError as exc:
        print(f"can-protocol ids: error: {exc}", file=sys.stderr)
        return 2
    for function, node, fid in sorted(id_table(config), key=lambda row: row[2]):
        print(json.dumps({"id": f"0x{fid:03X}", "function": function.name, "node": node,
                          "data_id": f"0x{data_id(function, node):02X}"}))
    violations = priority_violations(config)
    print(json.dumps({"priority_violations": len(violations), "examples": violations[:3]}))
    return 0


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``ids``."""
    parser = subparsers.add_parser("ids", help="frame-id table for given node ids")
    add_bus_arguments(parser)
    parser.set_defaults(func=_do_ids)
