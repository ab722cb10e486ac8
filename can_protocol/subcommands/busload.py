"""``can-protocol busload``: worst-case bus load of the contract as JSON."""

from __future__ import annotations

import argparse
import json
import sys

from can_protocol.budget import busload
from can_protocol.ids import BusConfig
from can_protocol.moteus_budget import moteus_busload
from can_protocol.odrive_budget import lowest_standard_bitrate, odrive_busload


def _do_busload(args: argparse.Namespace) -> int:
    if args.drives == "moteus":
        result = moteus_busload(args.rate, args.schedule, args.bitrate,
                                int(args.data_bitrate or 5_000_000), contract_fd=args.fd)
    elif args.drives == "odrive":
        if args.fd:
            print("can-protocol busload: error: CANSimple drives are classic CAN (no --fd)",
                  file=sys.stderr)
            return 2
        result = odrive_busload(args.rate, args.schedule, args.bitrate,
                                firmware=args.firmware, encoder_hz=args.encoder_hz,
                                heartbeat_hz=args.heartbeat_hz)
    else:
        config = BusConfig(bitrate=args.bitrate)
        result = busload(args.rate, args.schedule, config, fd=args.fd,
                         data_bitrate=args.data_bitrate)
        if not args.fd:
            result["lowest_standard_bitrate"] = lowest_standard_bitrate(
                result["worst_case_bits_per_s"])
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
    parser.add_argument("--rate", type=float, default=500.0, metavar="HZ",
                        help="control rate [Hz] (default 500)")
    parser.add_argument("--schedule", choices=("hil", "robot"), default="hil",
                        help="hil: with the lock-step frames (default, the worst case); "
                             "robot: without")
    parser.add_argument("--bitrate", type=int, default=1_000_000, help="nominal bit rate")
    parser.add_argument("--fd", action="store_true",
                        help="the CAN FD variant (same payloads, bit-rate switch)")
    parser.add_argument("--data-bitrate", type=float, default=None,
                        help="CAN FD data-phase bit rate (default 5e6)")
    parser.add_argument("--drives", choices=("sphere", "odrive", "moteus"), default="sphere",
                        help="drive family on the bus (default sphere, the contract's)")
    parser.add_argument("--firmware", choices=("0.6", "0.5"), default="0.6",
                        help="ODrive firmware line (with --drives odrive)")
    parser.add_argument("--encoder-hz", type=float, default=None,
                        help="ODrive encoder-estimate rate (default: the control rate)")
    parser.add_argument("--heartbeat-hz", type=float, default=200.0,
                        help="ODrive heartbeat rate (default 200: the shipped 5 ms heartbeat)")
    parser.add_argument("--frames", action="store_true", help="include the per-frame table")
    parser.add_argument("--check", action="store_true",
                        help="exit status 1 when the load exceeds the 0.5 budget")
    parser.add_argument("--indent", type=int, default=None, help="pretty-print JSON")
    parser.set_defaults(func=_do_busload)
