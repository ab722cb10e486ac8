"""``can-protocol busload``: worst-case bus load of the contract as JSON.

``--drives`` names the drive family on the bus (:mod:`can_protocol.families`); the
family's bus-load schedule computes the result and adds its own options (a group of
``--help`` per family).
"""

from __future__ import annotations

import argparse
import json
import sys

from can_protocol import families
from can_protocol.argtypes import number
from can_protocol.secoc.budget import authenticated_busload

#: The nominal bit rates :class:`BusConfig` accepts; the data phase of CAN FD is no slower.
_BITRATE = number(minimum=10_000, maximum=1_000_000, integer=True)
_DATA_BITRATE = number(minimum=10_000, maximum=20_000_000)


def _error(text: str) -> int:
    print(f"can-protocol busload: error: {text}", file=sys.stderr)
    return 2


def _do_busload(args: argparse.Namespace) -> int:
    if args.data_bitrate is not None and args.data_bitrate < args.bitrate:
        return _error(f"argument --data-bitrate: {args.data_bitrate:g} is below the nominal "
                      f"--bitrate {args.bitrate}; the data phase is no slower")
    if args.auth and args.drives != "sphere":
        return _error("argument --auth: the authenticated schedule is the contract's own "
                      "(--drives sphere); drives that cannot check a MAC stay outside it "
                      "(docs/drives.md)")
    try:
        if args.auth:
            result = authenticated_busload(
                args.rate, args.schedule, args.fd, args.bitrate,
                args.data_bitrate if args.data_bitrate is not None else 5e6)
        else:
            schedule = families.entry(args.drives).load("budget")
            result = schedule.busload(args)
    except families.UnknownFamily as exc:
        return _error(f"argument --drives: {exc}")
    except ValueError as exc:
        return _error(str(exc))
    if not args.frames:
        result.pop("frames")
    print(json.dumps(result, indent=args.indent))
    return 0 if result["fits_budget"] or not args.check else 1


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``busload``."""
    parser = subparsers.add_parser(
        "busload", help="worst-case bit-stuffed bus load for a control rate (JSON)",
        description="Worst-case bus load of the DBC's frames for a schedule; "
                    "worst_case_load is a fraction of the nominal bit rate.")
    parser.add_argument("--rate", type=number(minimum=0, exclusive_minimum=True),
                        default=500.0, metavar="HZ", help="control rate [Hz], > 0 (default 500)")
    parser.add_argument("--schedule", choices=("hil", "robot"), default="hil",
                        help="hil: with the lock-step frames (default, the worst case); "
                             "robot: without")
    parser.add_argument("--bitrate", type=_BITRATE, default=1_000_000,
                        help="nominal bit rate, 10000..1000000 (default 1000000)")
    parser.add_argument("--fd", action="store_true",
                        help="the CAN FD variant (same payloads, bit-rate switch)")
    parser.add_argument("--data-bitrate", type=_DATA_BITRATE, default=None,
                        help="CAN FD data-phase bit rate, from --bitrate to 2e7 (default 5e6)")
    names = families.names()
    parser.add_argument("--drives", choices=names, default="sphere",
                        help="drive family on the bus (default sphere, the contract's)")
    parser.add_argument("--auth", action="store_true",
                        help="with authentication (docs/protocol.md): its load beside the "
                             "unauthenticated one, the budget (0.55 classic, 0.50 FD), the "
                             "torque frames' worst-case response time and the time from a "
                             "forged frame to the safe state")
    parser.add_argument("--frames", action="store_true", help="include the per-frame table")
    parser.add_argument("--check", action="store_true",
                        help="exit status 1 when the load exceeds the 0.5 budget")
    parser.add_argument("--indent", type=int, default=None, help="pretty-print JSON")
    for name in names:
        group = parser.add_argument_group(f"--drives {name}")
        families.entry(name).load("budget").add_arguments(group)
    parser.set_defaults(func=_do_busload)
