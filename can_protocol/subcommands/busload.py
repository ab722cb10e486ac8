"""``can-protocol busload``: worst-case bus load of the contract as JSON."""

from __future__ import annotations

import argparse
import json
import sys

from can_protocol.argtypes import number
from can_protocol.budget import busload
from can_protocol.cubemars_budget import cubemars_busload
from can_protocol.ids import BusConfig
from can_protocol.moteus_budget import moteus_busload
from can_protocol.odrive_budget import lowest_standard_bitrate, odrive_busload

#: The nominal bit rates :class:`BusConfig` accepts; the data phase of CAN FD is no slower.
_BITRATE = number(minimum=10_000, maximum=1_000_000, integer=True)
_DATA_BITRATE = number(minimum=10_000, maximum=20_000_000)


def _do_busload(args: argparse.Namespace) -> int:
    if args.data_bitrate is not None and args.data_bitrate < args.bitrate:
        print(f"can-protocol busload: error: argument --data-bitrate: {args.data_bitrate:g} is "
              f"below the nominal --bitrate {args.bitrate}; the data phase is no slower",
              file=sys.stderr)
        return 2
    if args.drives == "moteus":
        result = moteus_busload(args.rate, args.schedule, args.bitrate,
                                int(args.data_bitrate or 5_000_000), contract_fd=args.fd)
    elif args.drives == "cubemars":
        if args.fd:
            print("can-protocol busload: error: MIT-mode drives are classic CAN (no --fd)",
                  file=sys.stderr)
            return 2
        result = cubemars_busload(args.rate, args.schedule, args.bitrate)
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
    parser.add_argument("--drives", choices=("sphere", "odrive", "moteus", "cubemars"),
                        default="sphere",
                        help="drive family on the bus (default sphere, the contract's)")
    parser.add_argument("--firmware", choices=("0.6", "0.5"), default="0.6",
                        help="ODrive firmware line (with --drives odrive)")
    parser.add_argument("--encoder-hz", type=number(minimum=0), default=None,
                        help="ODrive encoder-estimate rate (default: the control rate)")
    parser.add_argument("--heartbeat-hz", type=number(minimum=0), default=200.0,
                        help="ODrive heartbeat rate (default 200: the shipped 5 ms heartbeat)")
    parser.add_argument("--frames", action="store_true", help="include the per-frame table")
    parser.add_argument("--check", action="store_true",
                        help="exit status 1 when the load exceeds the 0.5 budget")
    parser.add_argument("--indent", type=int, default=None, help="pretty-print JSON")
    parser.set_defaults(func=_do_busload)
