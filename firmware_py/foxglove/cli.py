"""``firmware-py bridge``: arguments and the start of the live Foxglove bridge.

    firmware-py bridge [--foxglove HOST:PORT] [--interface socketcan] [--channel can0]
                       [--config F] [--nice N]

The bridge lowers its own CPU priority first (``--nice``, default 10, the console's),
before any of its threads exists, so the controller's loop gets the CPU before it does.
foxglove-sdk is imported only when the bridge starts.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from typing import Any

from can_protocol.hardening import lower_priority
from firmware_py.runtime.bus import add_bus_arguments, make_bus

__all__ = ["DEFAULT_ADDRESS", "DEFAULT_NICE", "add_bridge_parser"]

DEFAULT_ADDRESS = "127.0.0.1:8765"
#: niceness of the bridge unless told otherwise: the console's (below the controller)
DEFAULT_NICE = 10


def add_bridge_parser(sub: Any) -> None:
    """Register the ``bridge`` subcommand on an argparse subparsers object."""
    p = sub.add_parser("bridge", help="serve the bus live to Foxglove (WebSocket)")
    add_bus_arguments(p)
    p.add_argument("--foxglove", default=DEFAULT_ADDRESS, metavar="HOST:PORT",
                   help=f"where the Foxglove WebSocket server listens (default "
                        f"{DEFAULT_ADDRESS}; 0.0.0.0 opens it to the network)")
    p.add_argument("--config", metavar="F",
                   help="controller TOML: node ids ([bus]), drive family ([drives]), sizes")
    p.add_argument("--nice", type=int, default=DEFAULT_NICE, metavar="N",
                   help=f"run at niceness N, 0..19, below the controller (default "
                        f"{DEFAULT_NICE}; 0 keeps the priority)")
    p.set_defaults(func=_do_bridge)


def _do_bridge(args: argparse.Namespace) -> int:
    import can

    from can_protocol.collector import freeze_heap
    from firmware_py.foxglove.bridge import Bridge, parse_address
    from firmware_py.foxglove.setup import load_setup

    try:
        host, port = parse_address(args.foxglove)
        nice = lower_priority(args.nice)          # before the notifier's and server's threads
        setup = load_setup(args.config)
    except ValueError as exc:
        print(f"firmware-py bridge: error: {exc}", file=sys.stderr)
        return 2
    done = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: done.set())
    try:
        bridge = Bridge(host, port, setup)
    except Exception as exc:  # noqa: BLE001 - the SDK's bind errors have their own types
        print(f"firmware-py bridge: error: cannot serve on {host}:{port}: {exc}",
              file=sys.stderr)
        return 2
    bus = make_bus(args.interface, args.channel, fd=bridge.channels.adapter.fd)
    # as the console: CPython's passes stay on, the start-up heap is never walked again
    # (can_protocol.collector)
    freeze_heap()
    notifier = can.Notifier(bus, [bridge], timeout=0.1)
    print(f"firmware-py bridge: {args.interface} {args.channel} -> ws://{host}:{bridge.port} "
          f"(nice {nice})", flush=True)
    try:
        done.wait()
    finally:
        notifier.stop()
        bus.shutdown()
        bridge.stop()
    print(f"firmware-py bridge: {bridge.frames} frames served", flush=True)
    return 0
