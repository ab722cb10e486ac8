"""``firmware-py``: the controller process of the sphere robot.

    firmware-py run --config F [--interface socketcan] [--channel can0] [--lockstep]
                    [--record FILE [--record-max-bytes N]] [--duration S] [--max-steps N]
                    [--idle-timeout S] [--startup-timeout S]
    firmware-py command {arm,disarm,clear,release,estop} [--interface ...] [--channel ...]
    firmware-py command drive --vx VX --vy VY [--for S] [--interface ...] [--channel ...]
    firmware-py monitor [--interface ...] [--channel ...] [--config F] | --trace FILE
    firmware-py bridge [--foxglove HOST:PORT] [--interface ...] [--channel ...] [--config F]
    firmware-py teleop [--step V] [--max-speed V] [--interface ...] [--channel ...]
    firmware-py calibrate-radius --config F --trace T --distance M [--distance-std M]
                    [--start S] [--end S]
    firmware-py precompile [--config F ...] [--cache-dir D]
    firmware-py keys {generate --out FILE,next --file FILE,promote --file FILE,retire --file FILE}

The runtime (and with it every numba kernel) is imported only once the kernel cache is
configured (``--cache-dir``, :mod:`firmware_py.kernel_cache`): numba picks a kernel's
cache directory when the kernel's module is imported.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from collections.abc import Sequence
from pathlib import Path

from firmware_py import kernel_cache
from firmware_py.cli_args import (
    add_auth_arguments,
    finite,
    non_negative,
    operator_auth,
    positive,
    positive_int,
)

__all__ = ["main"]


def _build_parser() -> argparse.ArgumentParser:
    from can_protocol.outputs import output_file_argument
    from can_protocol.recording import size_argument
    from firmware_py.foxglove.cli import add_bridge_parser
    from firmware_py.keys_cli import add_keys_parser
    from firmware_py.monitor.cli import add_monitor_parser
    from firmware_py.runtime.bus import add_bus_arguments
    from firmware_py.runtime.operator import COMMANDS

    parser = argparse.ArgumentParser(prog="firmware-py",
                                     description="Controller process of the sphere robot.")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    run = sub.add_parser("run", help="run the controller on a CAN bus")
    run.add_argument("--config", required=True, help="scenario / controller TOML file")
    add_bus_arguments(run)
    mode = run.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", dest="lockstep", action="store_const", const=True,
                      default=None, help="virtual time from the bench's step frames")
    mode.add_argument("--realtime", dest="lockstep", action="store_const", const=False,
                      help="fixed-rate loop on the wall clock")
    run.add_argument("--record", metavar="FILE", type=output_file_argument,
                     help="record the bus (.log/.asc/.blf/.csv; the folder must exist)")
    run.add_argument("--record-max-bytes", type=size_argument, metavar="N",
                     help="rotate the recording at N bytes (e.g. 50000000, 10M, 1G; K/M/G are "
                          "powers of 1024, KB/MB/GB of 1000); full parts are renamed "
                          "<stem>_<time>_#<n><suffix>")
    run.add_argument("--duration", type=positive, metavar="S", help="real time: stop after S s")
    run.add_argument("--max-steps", type=positive_int, metavar="N",
                     help="lock-step: stop after N steps")
    run.add_argument("--kernel-filters", action="store_true",
                     help="receive only the controller's frames (kernel filters on socketcan)")
    run.add_argument("--idle-timeout", type=positive, default=10.0, metavar="S",
                     help="lock-step: stop after S s without a frame (default 10)")
    run.add_argument("--startup-timeout", type=positive, default=60.0, metavar="S",
                     help="lock-step: wait at least S s for the bench's first frame "
                          "(default 60)")
    _add_cache_argument(run)
    run.set_defaults(func=_do_run)
    cmd = sub.add_parser("command", help="send an operator command to the controller")
    cmd.add_argument("what", choices=sorted(COMMANDS) + ["drive"],
                     help="arm, disarm, clear (a fault), release (an E-stop), estop, drive "
                          "(velocity setpoints for --for S, then the robot brakes to rest; "
                          "or --to X Y: go to the point and hold it)")
    cmd.add_argument("--vx", type=finite, default=0.0, help="drive: velocity along x [m/s]")
    cmd.add_argument("--vy", type=finite, default=0.0, help="drive: velocity along y [m/s]")
    cmd.add_argument("--for", dest="for_s", type=non_negative, default=1.0, metavar="S",
                     help="drive: send setpoints for S s (default 1)")
    cmd.add_argument("--to", nargs=2, type=finite, metavar=("X", "Y"),
                     help="drive: target point [m]: the robot plans a path there within its "
                          "limits and holds it at rest (no timeout; a velocity cancels it)")
    cmd.add_argument("--speed", type=non_negative, default=0.0, metavar="V",
                     help="drive --to: cruise speed [m/s], 0..0.75 in 0.05 steps (default 0: "
                          "the controller's speed limit)")
    add_bus_arguments(cmd)
    add_auth_arguments(cmd)
    cmd.set_defaults(func=_do_command)
    add_monitor_parser(sub)
    add_bridge_parser(sub)
    tel = sub.add_parser("teleop", help="drive the robot with the arrow keys (setpoints)")
    tel.add_argument("--step", type=positive, default=0.05, metavar="V",
                     help="velocity change per key press [m/s] (default 0.05)")
    tel.add_argument("--max-speed", type=positive, default=0.5, metavar="V",
                     help="speed limit of the keys [m/s] (default 0.5)")
    add_bus_arguments(tel)
    add_auth_arguments(tel)
    tel.set_defaults(func=_do_teleop)
    cal = sub.add_parser("calibrate-radius",
                         help="rolling-radius scale from a recorded roll between two marks")
    cal.add_argument("--config", required=True, help="scenario / controller TOML file")
    cal.add_argument("--trace", required=True, help="recorded roll (.log/.asc/.blf/.csv)")
    cal.add_argument("--distance", type=positive, required=True, metavar="M",
                     help="tape-measured distance between the start and end marks [m]")
    cal.add_argument("--distance-std", type=positive, default=0.002, metavar="M",
                     help="standard deviation of that measurement [m] (default 0.002)")
    cal.add_argument("--start", type=non_negative, metavar="S",
                     help="roll starts S s after the trace's first frame (at rest)")
    cal.add_argument("--end", type=non_negative, metavar="S", help="roll ends S s after it")
    cal.set_defaults(func=_do_calibrate)
    pre = sub.add_parser("precompile", help="compile the controller's kernels into the cache "
                         "(run at install)")
    pre.add_argument("--config", action="append", metavar="F",
                     help="scenario / controller TOML file (repeatable; default: every "
                          "scenario shipped with the package)")
    _add_cache_argument(pre)
    pre.add_argument("--no-verify", dest="verify", action="store_false",
                     help="skip the check that a fresh process loads every kernel")
    pre.set_defaults(func=_do_precompile)
    add_keys_parser(sub)
    return parser


def _add_cache_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--cache-dir", metavar="D",
                        help="base directory of the compiled-kernel cache (default "
                             "$FIRMWARE_PY_CACHE_DIR, $NUMBA_CACHE_DIR or "
                             "~/.cache/sphere-hil/numba); a subdirectory per kernel version")


def _do_run(args: argparse.Namespace) -> int:
    if args.record_max_bytes is not None and args.record is None:
        print("firmware-py run: error: --record-max-bytes needs --record FILE", file=sys.stderr)
        return 2
    from can_protocol.recording import recording_target
    from firmware_py.control.registry import load_controller_config

    if args.record is not None:
        recording_target(args.record)     # a bad suffix or folder: RecordingError, at once
    # the config first: a missing or broken file is reported before the runtime's
    # stacks (the estimator's, the kernels) are imported, in a fraction of the time
    config = load_controller_config(args.config)
    from can_protocol import BusConfig
    from can_protocol.secoc import FreshnessStateError, KeyFileError
    from firmware_py.runtime.bus import make_bus
    from firmware_py.runtime.core import receive_filters
    from firmware_py.runtime.process import run_controller

    auth = getattr(config, "auth", None)
    filters = receive_filters(getattr(config, "bus", None) or BusConfig(),
                              getattr(config, "drives", None),
                              auth=auth is not None and auth.enabled) \
        if args.kernel_filters else None
    from firmware_py.drives import family_class
    drives = getattr(config, "drives", None)
    fd = (getattr(config, "bus", None) or BusConfig()).fd or (
        drives is not None and family_class(drives.kind).fd)
    try:
        with make_bus(args.interface, args.channel, can_filters=filters, fd=fd) as bus:
            core = run_controller(config, bus, lockstep=args.lockstep, record=args.record,
                                  record_max_bytes=args.record_max_bytes,
                                  duration_s=args.duration, max_steps=args.max_steps,
                                  idle_timeout_s=args.idle_timeout,
                                  startup_timeout_s=args.startup_timeout)
    except (KeyFileError, FreshnessStateError) as exc:
        print(f"firmware-py run: error: authentication: {exc}", file=sys.stderr)
        return 2
    print(f"firmware-py: final state {core.state}"
          + (f", fault {core.fault_reason}" if core.fault_reason else ""), file=sys.stderr)
    return 0


def _auth_or_error(args: argparse.Namespace, tool: str):
    from can_protocol.secoc import FreshnessStateError, KeyFileError

    try:
        return operator_auth(args), None
    except (KeyFileError, FreshnessStateError) as exc:
        print(f"firmware-py {tool}: error: authentication: {exc}", file=sys.stderr)
        return None, 2


def _do_command(args: argparse.Namespace) -> int:
    from firmware_py.runtime.bus import make_bus
    from firmware_py.runtime.operator import send_command

    auth, failed = _auth_or_error(args, "command")
    if failed:
        return failed
    if args.what == "drive":
        from firmware_py.runtime.operator import DriveInterrupted, send_setpoints, send_target

        try:
            with make_bus(args.interface, args.channel) as bus:
                if args.to is not None:
                    n = send_target(bus, args.to[0], args.to[1], args.speed, auth=auth)
                else:
                    n = send_setpoints(bus, args.vx, args.vy, args.for_s, auth=auth)
        except DriveInterrupted as exc:
            print(f"firmware-py: interrupted: {exc}", file=sys.stderr)
            return 130
        except ValueError as exc:
            print(f"firmware-py command drive: error: {exc}", file=sys.stderr)
            return 2
        if args.to is not None:
            print(f"firmware-py: sent the target point ({args.to[0]:g}, {args.to[1]:g}) m "
                  f"({n} frames)", file=sys.stderr)
        else:
            print(f"firmware-py: sent {n} setpoints ({args.vx:g}, {args.vy:g}) m/s",
                  file=sys.stderr)
        return 0
    with make_bus(args.interface, args.channel) as bus:
        msg = send_command(bus, args.what, auth=auth)
    print(f"firmware-py: sent {args.what} ({msg.arbitration_id:03X}#{bytes(msg.data).hex()})",
          file=sys.stderr)
    return 0


def _terminal() -> bool:
    """Whether the keys and the screen are a terminal (curses needs both)."""
    return sys.stdin.isatty() and sys.stdout.isatty()


def _do_teleop(args: argparse.Namespace) -> int:
    if not _terminal():
        print("firmware-py teleop: error: the arrow keys need a terminal (stdin and stdout "
              "are not one); run it in a terminal, or send setpoints with "
              "'firmware-py command drive'", file=sys.stderr)
        return 2
    import curses

    from firmware_py.runtime.bus import make_bus
    from firmware_py.runtime.operator import TELEOP_HELP, teleop_loop

    auth, failed = _auth_or_error(args, "teleop")
    if failed:
        return failed

    def loop(screen) -> None:
        screen.nodelay(True)
        screen.keypad(True)

        def read_key() -> str:
            try:
                return screen.getkey()
            except curses.error:          # no key pressed (non-blocking)
                return ""

        def show(line: str) -> None:
            screen.erase()
            screen.addstr(0, 0, TELEOP_HELP)
            screen.addstr(1, 0, line)
            screen.refresh()

        with make_bus(args.interface, args.channel) as bus:
            teleop_loop(bus, read_key, show, args.step, args.max_speed, auth=auth)

    try:
        curses.wrapper(loop)
    except curses.error as exc:        # e.g. TERM names no terminal curses knows
        print(f"firmware-py teleop: error: the terminal cannot be driven by curses: {exc}",
              file=sys.stderr)
        return 2
    return 0


def _do_calibrate(args: argparse.Namespace) -> int:
    from can_protocol.tracefile import TraceFileError
    from firmware_py.control.registry import load_controller_config
    from firmware_py.estimation.calibration import CalibrationError
    from firmware_py.runtime.calibrate import calibrate_from_trace

    config = load_controller_config(args.config)
    try:
        result, imu = calibrate_from_trace(config, args.trace, args.distance,
                                           args.distance_std, args.start, args.end)
    except TraceFileError as exc:
        print(f"firmware-py: error: {exc}", file=sys.stderr)
        return 2
    except CalibrationError as exc:
        print(f"firmware-py: calibration failed: {exc}", file=sys.stderr)
        return 1
    report = result.as_dict()
    report.update(trace_frames=imu.frames, rejected_imu_frames=dict(imu.rejected),
                  unpaired_accel_frames=imu.unpaired_accel)
    print(json.dumps(report))
    print(f"firmware-py: put this in [estimator]: rolling_radius_scale = {result.scale:.5f}"
          f"  (+- {result.scale_std:.5f}; effective radius {result.radius_m:.4f} m)",
          file=sys.stderr)
    return 0


def _do_precompile(args: argparse.Namespace) -> int:
    from firmware_py.runtime.precompile import precompile, shipped_configs

    cache = kernel_cache.current()
    configs = [Path(c) for c in args.config] if args.config else shipped_configs()
    return precompile(configs, cache, verify=args.verify)


def _configure_cache(args: argparse.Namespace) -> None:
    """Point the kernel cache at ``--cache-dir`` before the runtime is imported.

    precompile: an unwritable directory is an error (exit 2). run: a warning, and the
    controller compiles what it cannot load (a slow start, not a refusal to run)."""
    strict = args.command == "precompile"
    cache_dir = getattr(args, "cache_dir", None)
    if cache_dir is None and not strict:
        info = kernel_cache.current()
    else:
        info = kernel_cache.configure(cache_dir, strict=strict)
    if info is not None and info.error:
        logging.getLogger("firmware_py").warning("%s; kernels compile at every start",
                                                 info.error)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``firmware-py``; returns the process exit status (130 after
    Ctrl-C before the loop runs or during a command: the loop itself stops cleanly on
    SIGINT, :mod:`can_protocol.shell`)."""
    from can_protocol.shell import remember_interrupts

    restore = remember_interrupts()   # a Ctrl-C a finaliser swallows still stops the run
    try:
        return _main(argv)
    except KeyboardInterrupt:
        print("firmware-py: interrupted", file=sys.stderr)
        return 130
    finally:
        restore()


def _config_files(args: argparse.Namespace) -> list[str]:
    """The scenario files the subcommand was given (``--config``, once or repeated)."""
    value = getattr(args, "config", None)
    if value is None:
        return []
    return [value] if isinstance(value, str | Path) else list(value)


def _main(argv: Sequence[str] | None) -> int:
    from can_protocol.recording import RecordingError
    from firmware_py.config.typed import ConfigError, load_toml
    from firmware_py.runtime.bus import BusSpecError

    args = _build_parser().parse_args(argv)
    logging.basicConfig(level=logging.WARNING - 10 * min(args.verbose, 2),
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    try:
        # a missing, unreadable or malformed config file is reported before the
        # subcommand imports its stacks (the codecs, the kernels, the estimator): the same
        # error as the subcommand's own, in a fraction of the time
        for path in _config_files(args):
            load_toml(path)
        _configure_cache(args)
        return int(args.func(args) or 0)
    except (ConfigError, BusSpecError, RecordingError, OSError) as exc:
        print(f"firmware-py: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
