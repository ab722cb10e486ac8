"""``hil-bench emulate``: the plant emulator on a CAN bus (lock-step or real time)."""

from __future__ import annotations

import argparse
import sys

from can_protocol import families
from can_protocol.argtypes import number, output_file
from can_protocol.recording import size_argument
from hil_bench.buses import add_bus_arguments

__all__ = ["add_subparser"]

_POSITIVE = number(minimum=0, exclusive_minimum=True)


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("emulate", help="emulate the robot on a CAN bus",
                              description="Emulate the robot of a scenario (true plant, drives, "
                                          "sensors, fault injection) on a CAN bus.")
    p.add_argument("--config", required=True, help="scenario TOML file")
    add_bus_arguments(p, default_interface="socketcan", default_channel="vcan0")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", dest="lockstep", action="store_const", const=True,
                      default=None, help="virtual time: wait for the controller every step")
    mode.add_argument("--realtime", dest="lockstep", action="store_const", const=False,
                      help="wall clock")
    p.add_argument("--record", metavar="FILE", type=output_file,
                   help="record the bus (.log/.asc/.blf/.csv; in a folder that exists)")
    p.add_argument("--record-max-bytes", type=size_argument, metavar="N",
                   help="rotate the recording at N bytes (e.g. 50000000, 10M, 1G; K/M/G are "
                        "powers of 1024, KB/MB/GB of 1000); full parts are renamed "
                        "<stem>_<time>_#<n><suffix>")
    p.add_argument("--duration", type=_POSITIVE, metavar="S",
                   help="plant time after release (default [scenario] duration_s)")
    p.add_argument("--fault", action="append", default=[], metavar="SPEC",
                   help="KIND[:TARGET[:START[:DURATION[:VALUE]]]], repeatable "
                        "(e.g. drop_stream:imu:2.0)")
    p.add_argument("--drive-fault", dest="drive_faults", action="append", default=[],
                   type=lambda spec: (None, spec), metavar="SPEC",
                   help="a fault of the scenario's drives: KIND:NODE[:START[:DURATION]] in "
                        "plant time, repeatable (KIND one of the family's, docs/drives.md)")
    for name in families.names():
        # --<family>-fault: the same, and the scenario's drives must be of that family
        p.add_argument(f"--{name}-fault", dest="drive_faults", action="append",
                       type=lambda spec, name=name: (name, spec), metavar="SPEC",
                       help=f"as --drive-fault, for {name} drives")
    p.add_argument("--no-noise", dest="noise", action="store_false",
                   help="ideal sensors (quantised, no noise or bias)")
    p.add_argument("--seed", type=int, default=1, help="sensor noise seed (default 1)")
    p.add_argument("--no-auto-arm", dest="auto_arm", action="store_false",
                   help="do not send the arm command when the controller is ready")
    p.add_argument("--kernel-filters", action="store_true",
                   help="receive only the robot's frames (kernel filters on socketcan)")
    p.add_argument("--timeout", type=_POSITIVE, default=2.0, metavar="S",
                   help="lock-step: wait this long for step-done (default 2)")
    p.add_argument("--startup-timeout", type=_POSITIVE, default=60.0, metavar="S",
                   help="lock-step: wait this long for the controller's first status before "
                        "the first step; real time: stop (exit 1) when the robot is not "
                        "released this long after the start (default 60; a controller "
                        "compiling its kernels cold takes longer on a slow computer)")
    p.set_defaults(func=_do_emulate)


def _do_emulate(args: argparse.Namespace) -> int:
    # imported here: every subcommand's parser is built at start, and the emulator pulls
    # in the plant and its kernels
    from can_protocol import BusConfig
    from can_protocol.recording import RecordingError
    from can_protocol.secoc import FreshnessStateError, KeyFileError
    from firmware_py.config.typed import ConfigError
    from hil_bench.buses import BusSpecError, bus_error_text, make_bus
    from hil_bench.emulator.config import parse_fault_spec
    from hil_bench.emulator.factory import (
        emulator_receive_filters,
        parse_drive_faults,
        require_family,
        with_drive_faults,
    )
    from hil_bench.hil.emulate import run_emulator
    from hil_bench.scenario import load_scenario

    if args.record_max_bytes is not None and args.record is None:
        print("hil-bench emulate: error: --record-max-bytes needs --record FILE",
              file=sys.stderr)
        return 2
    try:
        scenario = load_scenario(args.config)
        faults = tuple(parse_fault_spec(s) for s in args.fault)
        drives = getattr(scenario, "drives", None)
        family = drives.kind if drives is not None else "sphere"
        for name, spec in args.drive_faults:
            option = f"--{name}-fault" if name is not None else "--drive-fault"
            require_family(scenario, name or family, option)
            scenario = with_drive_faults(scenario, name or family,
                                         parse_drive_faults(scenario, [spec], option), option)
        filters = emulator_receive_filters(scenario) if args.kernel_filters else None
        fd = (getattr(scenario, "bus", None) or BusConfig()).fd or families.entry(family).fd
        try:
            bus = make_bus(args.interface, args.channel, can_filters=filters, fd=fd)
        except OSError as exc:
            print(f"hil-bench emulate: error: {bus_error_text(args.interface, args.channel, exc)}",
                  file=sys.stderr)
            return 2
        with bus:
            emu = run_emulator(scenario, bus, lockstep=args.lockstep, record=args.record,
                               record_max_bytes=args.record_max_bytes,
                               duration_s=args.duration, extra_faults=faults, noise=args.noise,
                               seed=args.seed, auto_arm=args.auto_arm, timeout_s=args.timeout,
                               startup_timeout_s=args.startup_timeout)
    except (ConfigError, BusSpecError, RecordingError, OSError, KeyFileError,
            FreshnessStateError) as exc:
        print(f"hil-bench emulate: error: {exc}", file=sys.stderr)
        return 2
    state = emu.controller_state.name if emu.controller_state is not None else "unknown"
    print(f"hil-bench emulate: plant time {emu.plant_time:.3f} s, controller {state}",
          file=sys.stderr)
    if emu.t_release is None:
        print("hil-bench emulate: the robot was never released (the controller never armed)",
              file=sys.stderr)
        return 1
    return 0
