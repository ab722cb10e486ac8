"""``firmware-py monitor``: arguments and the start of the console.

    firmware-py monitor [--interface socketcan] [--channel can0] [--config F]
                        [--refresh S] [--bitrate B] [--data-bitrate B] [--nice N]
                        [--foxglove [HOST:PORT]]
    firmware-py monitor --trace FILE [--speed X] [--config F] [--nice N]

Textual is imported only when the console starts. The console lowers its own CPU
priority first (``--nice``, default 10), before any of its threads exists, so that on a
busy computer the controller's loop gets the CPU before the operator's screen does.
"""

from __future__ import annotations

import argparse
import logging
import sys
from typing import Any

import can

import can_protocol as cp
from can_protocol.hardening import lower_priority
from firmware_py.cli_args import add_auth_arguments, operator_auth
from firmware_py.runtime.bus import add_bus_arguments, make_bus

__all__ = ["DEFAULT_NICE", "add_monitor_parser", "build_model"]

#: the console's niceness unless told otherwise: below a controller at nice 0 (and far
#: below one under SCHED_FIFO), still above batch jobs at 19
DEFAULT_NICE = 10

log = logging.getLogger(__name__)


def add_monitor_parser(sub: Any) -> None:
    """Register the ``monitor`` subcommand on an argparse subparsers object."""
    mon = sub.add_parser("monitor", help="operator's console: watch and command the bus")
    add_bus_arguments(mon)
    mon.add_argument("--trace", metavar="FILE",
                     help="replay a recorded trace (.log/.asc/.blf/.csv) at its own speed "
                          "instead of reading a bus (commands off)")
    mon.add_argument("--speed", type=float, default=1.0, help="trace replay speed (default 1)")
    mon.add_argument("--config", metavar="F",
                     help="controller TOML: node ids ([bus]) and drive family ([drives])")
    mon.add_argument("--refresh", type=float, default=0.25, metavar="S",
                     help="screen update period [s] (default 0.25)")
    mon.add_argument("--bitrate", type=float, default=1e6,
                     help="nominal bit rate for the bus load [bit/s] (default 1e6)")
    mon.add_argument("--data-bitrate", type=float, default=5e6,
                     help="CAN FD data-phase bit rate for the bus load [bit/s] (default 5e6)")
    mon.add_argument("--nice", type=int, default=DEFAULT_NICE, metavar="N",
                     help=f"run the console at niceness N, 0..19, so that it yields the CPU "
                          f"to the controller (default {DEFAULT_NICE}; 0 keeps the priority)")
    mon.add_argument("--foxglove", nargs="?", const="127.0.0.1:8765", metavar="HOST:PORT",
                     help="also serve the bus to Foxglove over WebSocket, as firmware-py "
                          "bridge does (default 127.0.0.1:8765; docs/foxglove.md)")
    add_auth_arguments(mon)
    mon.set_defaults(func=_do_monitor)


def build_model(config_path: str | None, bitrate: float = 1e6,
                data_bitrate: float = 5e6) -> Any:
    """The bus model for a controller configuration (None: the defaults)."""
    from firmware_py.monitor.model import BusModel

    if config_path is None:
        return BusModel(bitrate=bitrate, data_bitrate=data_bitrate)
    from firmware_py.control.registry import load_controller_config

    config = load_controller_config(config_path)
    return BusModel(getattr(config, "bus", None) or cp.BusConfig(),
                    getattr(config, "drives", None), bitrate=bitrate,
                    data_bitrate=data_bitrate)


def _terminal() -> bool:
    """Whether the keys and the screen are a terminal (Textual draws on stderr)."""
    return sys.stdin.isatty() and sys.__stderr__.isatty()


def _no_terminal() -> int:
    print("firmware-py monitor: error: the console needs a terminal (stdin and stderr are "
          "not one); run it in a terminal, or record the bus with 'firmware-py run --record' "
          "and read it with 'hil-bench trace summary'", file=sys.stderr)
    return 2


def _do_monitor(args: argparse.Namespace) -> int:
    from firmware_py.monitor.app import MonitorApp
    from firmware_py.monitor.commands import CommandPort
    from firmware_py.monitor.listener import ModelListener, TraceFeeder

    if not args.refresh > 0 or not args.speed > 0:
        print("firmware-py monitor: error: --refresh and --speed must be > 0", file=sys.stderr)
        return 2
    try:
        nice = lower_priority(args.nice)      # before the Notifier's and Textual's threads
    except ValueError as exc:                 # its range check: 0..19
        print(f"firmware-py monitor: error: --{exc}", file=sys.stderr)
        return 2
    log.info("console at nice %d", nice)
    try:
        model = build_model(args.config, args.bitrate, args.data_bitrate)
    except ValueError as exc:
        print(f"firmware-py monitor: error: {exc}", file=sys.stderr)
        return 2
    from can_protocol.secoc import FreshnessStateError, KeyFileError

    try:      # a console configured for authentication does not start without its key
        auth = operator_auth(args) if not args.trace else None
    except (KeyFileError, FreshnessStateError) as exc:
        print(f"firmware-py monitor: error: authentication: {exc}", file=sys.stderr)
        return 2
    listener = ModelListener(model)
    if args.trace:
        from can_protocol.tracefile import TraceFileError, check_trace_file

        try:    # a trace the console cannot read is said before anything is drawn
            check_trace_file(args.trace)
        except TraceFileError as exc:
            print(f"firmware-py monitor: error: {exc}", file=sys.stderr)
            return 2
    address = None
    if args.foxglove:
        from firmware_py.foxglove.bridge import parse_address

        try:
            address = parse_address(args.foxglove)
        except ValueError as exc:
            print(f"firmware-py monitor: error: --foxglove: {exc}", file=sys.stderr)
            return 2
    if not _terminal():
        return _no_terminal()
    bridge = None
    if address is not None:
        from firmware_py.foxglove.bridge import Bridge
        from firmware_py.foxglove.setup import load_setup

        try:
            bridge = Bridge(*address, load_setup(args.config))
        except Exception as exc:  # noqa: BLE001 - the SDK's bind errors have their own types
            print(f"firmware-py monitor: error: --foxglove: {exc}", file=sys.stderr)
            return 2
    try:
        if args.trace:
            feeder = TraceFeeder(args.trace, _Tee(listener, bridge) if bridge else listener,
                                 args.speed).start()
            try:
                MonitorApp(listener, None, args.refresh,
                           f"trace {args.trace} · nice {nice}").run()
            finally:
                feeder.stop()
            return 0
        bus = make_bus(args.interface, args.channel, fd=model.adapter.fd)
        notifier = can.Notifier(bus, [listener] + ([bridge] if bridge else []), timeout=0.1)
        try:
            port = CommandPort(bus, listener, model.bus, auth=auth)
            MonitorApp(listener, port, args.refresh,
                       f"{args.interface} {args.channel} · nice {nice}").run()
        finally:
            notifier.stop()
            bus.shutdown()
    finally:
        if bridge is not None:
            bridge.stop()
    return 0


class _Tee(can.Listener):
    """One trace feeder for the console and the Foxglove bridge."""

    def __init__(self, *listeners: can.Listener) -> None:
        self.listeners = listeners

    def on_message_received(self, msg: can.Message) -> None:
        for listener in self.listeners:
            listener.on_message_received(msg)

    def on_error(self, exc: Exception) -> None:
        for listener in self.listeners:
            listener.on_error(exc)
