"""Operator commands to the controller from a shell: arm, disarm, clear, release, E-stop,
velocity setpoints (``drive`` for a time, ``teleop`` from the arrow keys) and target points
(``drive --to``).

Each command is one E2E-protected frame. Its alive counter must follow the previous
command's (the receiver rejects a repeated counter and a jump), so the counter of each
stream is kept in a small state file between invocations; without it the first command
after a reboot of the tool may be rejected once as a counter jump (the receiver then
re-synchronises and the next one is accepted); where it lives and how it is kept
safe: :mod:`firmware_py.runtime.counters`.

On an authenticated bus (``auth``: the tool's :class:`~can_protocol.secoc.node.SecureNode`
as the ``Bench`` role, ``firmware-py command --key FILE``) the tool's first frame is a
freshness sync that starts a trip of its own (persisted in its freshness folder), and
every command carries its MAC (an ArmCmd in the frame; a Setpoint or TargetPoint on
classic CAN with its cryptographic PDU after it). The E-stop needs no key.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path

import can

import can_protocol as cp
from can_protocol.secoc.node import SecureNode, open_secure_node
from firmware_py.runtime.counters import default_state_file, read_counters, write_counters

__all__ = ["COMMANDS", "send_command", "default_state_file", "DriveInterrupted",
           "send_setpoints", "teleop_key", "SETPOINT_RATE_HZ", "send_target", "teleop_loop",
           "TELEOP_HELP", "put", "operator_node"]

SETPOINT_RATE_HZ = 20.0  # the DBC's allowance for Setpoint; the controller's timeout is longer

COMMANDS: dict[str, cp.ArmCommand | None] = {
    "arm": cp.ArmCommand.ARM, "disarm": cp.ArmCommand.DISARM,
    "clear": cp.ArmCommand.CLEAR_FAULT, "release": cp.ArmCommand.RELEASE_ESTOP, "estop": None,
}


class DriveInterrupted(KeyboardInterrupt):
    """Ctrl-C while setpoints or a target went out; the message says what was sent."""


def _counter(counters: dict, key: str) -> int:
    try:
        return int(counters.get(key, 0)) % 16
    except (TypeError, ValueError):
        return 0


def operator_node(key_file: str | Path, freshness_dir: str | Path | None = None,
                  config: cp.BusConfig | None = None) -> SecureNode:
    """The operator tool's secure node (role ``Bench``): the key file, and the tool's own
    freshness folder (default ``<key_file>.operator``, made on first use). Raises
    ``KeyFileError`` / ``FreshnessStateError`` naming the file."""
    folder = Path(freshness_dir) if freshness_dir else Path(f"{key_file}.operator")
    return open_secure_node(["Bench"], config or cp.BusConfig(), key_file, folder,
                            create=not folder.exists())


def put(bus: can.BusABC, msg: can.Message, auth: SecureNode | None = None) -> None:
    """Send one operator frame; on an authenticated bus secured (the trip's sync first)."""
    if auth is None:
        bus.send(msg)
        return
    frames = [] if auth.started else auth.start(request=False)
    for frame in frames + auth.protect([msg]):
        bus.send(frame)


def send_command(bus: can.BusABC, command: str, config: cp.BusConfig | None = None,
                 state_file: Path | None = None,
                 auth: SecureNode | None = None) -> can.Message:
    """Send ``command`` (a key of :data:`COMMANDS`) as the bench/operator node; return it.

    ``state_file``: the counter file (None: :func:`default_state_file`); ``auth``: the
    tool's secure node on an authenticated bus (module docstring)."""
    if command not in COMMANDS:
        raise ValueError(f"command {command!r} is not one of {list(COMMANDS)}")
    cfg = config or cp.BusConfig()
    path, counters = read_counters(state_file)
    key = "estop" if command == "estop" else "arm_cmd"
    counter = _counter(counters, key)
    if command == "estop":
        frame = cp.EStop(cfg.bench, counter, cp.FaultReason.OPERATOR)
        fid = cp.frame_id(cfg, cp.Function.ESTOP, cfg.bench)
    else:
        frame = cp.ArmCmd(cfg.controller, counter, COMMANDS[command])
        fid = cp.frame_id(cfg, cp.Function.ARM_CMD, cfg.controller)
    data = cp.encode_payload(frame)
    msg = can.Message(arbitration_id=fid, is_extended_id=False, data=data, dlc=len(data))
    put(bus, msg, auth)
    counters[key] = (counter + 1) % 16
    write_counters(path, counters)
    return msg


def send_setpoints(bus: can.BusABC, vx: float, vy: float, duration_s: float,
                   config: cp.BusConfig | None = None, state_file: Path | None = None,
                   rate_hz: float = SETPOINT_RATE_HZ,
                   sleep: Callable[[float], None] = time.sleep,
                   auth: SecureNode | None = None) -> int:
    """Send the velocity setpoint ``(vx, vy)`` [m/s] at ``rate_hz`` for ``duration_s``; the
    controller brakes to rest once they stop (its setpoint timeout). Returns frames sent."""
    if not (math.isfinite(vx) and math.isfinite(vy)) or not duration_s >= 0:
        raise ValueError(f"setpoint ({vx!r}, {vy!r}) for {duration_s!r} s is not valid")
    cfg = config or cp.BusConfig()
    n = max(1, int(round(duration_s * rate_hz)))
    return _send_counted(bus, cfg, cp.Function.SETPOINT, "setpoint", n, rate_hz, sleep,
                         state_file,
                         lambda alive: cp.Setpoint(cfg.controller, alive, 0, vx, vy),
                         stop=lambda alive: cp.Setpoint(cfg.controller, alive, 0, 0.0, 0.0),
                         auth=auth)


def _send_counted(bus: can.BusABC, cfg: cp.BusConfig, function: cp.Function, key: str,
                  n: int, rate_hz: float, sleep: Callable[[float], None],
                  state_file: Path | None, frame: Callable[[int], object],
                  stop: Callable[[int], object] | None = None,
                  auth: SecureNode | None = None) -> int:
    """Send ``frame(alive)`` ``n`` times at ``rate_hz``, the alive counter carried on from
    the last call of this kind (the counter file, so that separate commands are not seen
    as repeats by the controller's E2E check); returns ``n``.

    Ctrl-C (KeyboardInterrupt) in between sends ``stop(alive)`` (a zero setpoint: the
    robot brakes at once rather than after the controller's setpoint timeout), saves the
    counter of what went out and raises :class:`DriveInterrupted` saying so."""
    path, counters = read_counters(state_file)
    fid = cp.frame_id(cfg, function, cfg.controller)
    start = _counter(counters, key)            # the alive counter of the last call
    sent = 0

    def send(payload: object) -> None:
        nonlocal sent
        data = cp.encode_payload(payload)
        put(bus, can.Message(arbitration_id=fid, is_extended_id=False, data=data,
                             dlc=len(data)), auth)
        sent += 1

    try:
        for k in range(n):
            send(frame((start + k) % 16))
            if k + 1 < n:
                sleep(1.0 / rate_hz)
    except KeyboardInterrupt:
        done = sent
        if stop is not None:
            send(stop((start + sent) % 16))
        raise DriveInterrupted(f"sent {done} of {n} {key} frames"
                               + (", then a zero setpoint (the robot brakes to rest)"
                                  if stop is not None else "")) from None
    finally:
        counters[key] = (start + sent) % 16
        write_counters(path, counters)
    return n


def send_target(bus: can.BusABC, x: float, y: float, speed: float = 0.0,
                config: cp.BusConfig | None = None, state_file: Path | None = None,
                repeats: int = 3, rate_hz: float = SETPOINT_RATE_HZ,
                sleep: Callable[[float], None] = time.sleep,
                auth: SecureNode | None = None) -> int:
    """Send the target point ``(x, y)`` [m] at cruise ``speed`` [m/s] (0: the controller's
    limit) ``repeats`` times at ``rate_hz`` (the same target again changes nothing in the
    controller: repeats only cover a lost frame). The controller goes there and holds; no
    timeout applies. Returns frames sent; a value outside the frame's range is an error."""
    vals = (x, y, speed)
    if not all(math.isfinite(v) for v in vals) or not 0.0 <= speed <= 0.75 \
            or not (abs(x) <= 30.0 and abs(y) <= 30.0) or repeats < 1:
        raise ValueError(f"target ({x!r}, {y!r}) m at {speed!r} m/s is not valid "
                         "(|x|, |y| <= 30 m, speed 0..0.75 m/s)")
    cfg = config or cp.BusConfig()
    return _send_counted(bus, cfg, cp.Function.TARGET_POINT, "target_point", repeats,
                         rate_hz, sleep, state_file,
                         lambda alive: cp.TargetPoint(cfg.controller, alive, speed, x, y),
                         auth=auth)


TELEOP_HELP = "arrows: velocity, space: stop, q: quit"


def teleop_loop(bus: can.BusABC, read_key: Callable[[], str], show: Callable[[str], None],
                step: float = 0.05, vmax: float = 0.5, rate_hz: float = SETPOINT_RATE_HZ,
                sleep: Callable[[float], None] = time.sleep,
                state_file: Path | None = None, config: cp.BusConfig | None = None,
                auth: SecureNode | None = None) -> int:
    """The terminal loop of ``firmware-py teleop``: at ``rate_hz``, take the key pressed
    (``read_key()``: ``""`` when none, curses names such as ``"KEY_UP"``), update the
    velocity (:func:`teleop_key`), ``show`` the line with the velocity and speed, and send
    it as a setpoint. Quitting (q), or leaving by any exception (Ctrl-C, a lost
    terminal), sends a zero setpoint, so the robot brakes at once instead of coasting for
    the controller's timeout. Returns the setpoints sent."""
    vx = vy = 0.0
    sent = 0
    try:
        while True:
            vx, vy, done = teleop_key(vx, vy, read_key(), step, vmax)
            if done:
                break
            show(f"vx {vx:+.2f} m/s  vy {vy:+.2f} m/s  speed {math.hypot(vx, vy):.2f} m/s")
            sent += send_setpoints(bus, vx, vy, 0.0, config, state_file, auth=auth)
            sleep(1.0 / rate_hz)
    finally:
        show("stop: vx +0.00 m/s  vy +0.00 m/s  speed 0.00 m/s")
        sent += send_setpoints(bus, 0.0, 0.0, 0.0, config, state_file, auth=auth)
    return sent


def teleop_key(vx: float, vy: float, key: str, step: float, vmax: float
               ) -> tuple[float, float, bool]:
    """New ``(vx, vy, quit)`` after a key: arrows change the velocity by ``step`` (up/down
    along +x/-x, left/right along +y/-y, the robot's plane), space stops, q quits; the speed
    stays within ``vmax``."""
    dx, dy = {"KEY_UP": (step, 0.0), "KEY_DOWN": (-step, 0.0), "KEY_LEFT": (0.0, step),
              "KEY_RIGHT": (0.0, -step)}.get(key, (0.0, 0.0))
    if key in ("q", "Q"):
        return 0.0, 0.0, True
    if key == " ":
        return 0.0, 0.0, False
    vx, vy = vx + dx, vy + dy
    n = math.hypot(vx, vy)
    if n > vmax:
        vx, vy = vx * vmax / n, vy * vmax / n
    return vx, vy, False
