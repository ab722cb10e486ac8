"""Operator commands to the controller from a shell: arm, disarm, clear, release, E-stop,
velocity setpoints (``drive`` for a time, ``teleop`` from the arrow keys) and target points
(``drive --to``).

Each command is one E2E-protected frame. Its alive counter must follow the previous
command's (the receiver rejects a repeated counter and a jump), so the counter of each
stream is kept in a small state file between invocations; without it the first command
after a reboot of the tool may be rejected once as a counter jump (the receiver then
re-synchronises and the next one is accepted).
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable
from pathlib import Path

import can

import can_protocol as cp

__all__ = ["COMMANDS", "send_command", "default_state_file", "send_setpoints", "teleop_key",
           "SETPOINT_RATE_HZ", "send_target", "teleop_loop", "TELEOP_HELP"]

SETPOINT_RATE_HZ = 20.0  # the DBC's allowance for Setpoint; the controller's timeout is longer

COMMANDS: dict[str, cp.ArmCommand | None] = {
    "arm": cp.ArmCommand.ARM, "disarm": cp.ArmCommand.DISARM,
    "clear": cp.ArmCommand.CLEAR_FAULT, "release": cp.ArmCommand.RELEASE_ESTOP, "estop": None,
}


def default_state_file() -> Path:
    base = os.environ.get("XDG_RUNTIME_DIR") or os.environ.get("TMPDIR") or "/tmp"
    return Path(base) / "firmware-py-operator.json"


def send_command(bus: can.BusABC, command: str, config: cp.BusConfig | None = None,
                 state_file: Path | None = None) -> can.Message:
    """Send ``command`` (a key of :data:`COMMANDS`) as the bench/operator node; return it."""
    if command not in COMMANDS:
        raise ValueError(f"command {command!r} is not one of {list(COMMANDS)}")
    cfg = config or cp.BusConfig()
    state_file = state_file or default_state_file()
    try:
        counters = json.loads(state_file.read_text())
    except (OSError, ValueError):
        counters = {}
    key = "estop" if command == "estop" else "arm_cmd"
    counter = int(counters.get(key, 0)) % 16
    if command == "estop":
        frame = cp.EStop(cfg.bench, counter, cp.FaultReason.OPERATOR)
        fid = cp.frame_id(cfg, cp.Function.ESTOP, cfg.bench)
    else:
        frame = cp.ArmCmd(cfg.controller, counter, COMMANDS[command])
        fid = cp.frame_id(cfg, cp.Function.ARM_CMD, cfg.controller)
    data = cp.encode_payload(frame)
    msg = can.Message(arbitration_id=fid, is_extended_id=False, data=data, dlc=len(data))
    bus.send(msg)
    counters[key] = (counter + 1) % 16
    try:
        state_file.write_text(json.dumps(counters))
    except OSError:
        pass
    return msg


def _counters(state_file: Path) -> dict:
    try:
        return json.loads(state_file.read_text())
    except (OSError, ValueError):
        return {}


def send_setpoints(bus: can.BusABC, vx: float, vy: float, duration_s: float,
                   config: cp.BusConfig | None = None, state_file: Path | None = None,
                   rate_hz: float = SETPOINT_RATE_HZ,
                   sleep: Callable[[float], None] = time.sleep) -> int:
    """Send the velocity setpoint ``(vx, vy)`` [m/s] at ``rate_hz`` for ``duration_s``; the
    controller brakes to rest once they stop (its setpoint timeout). Returns frames sent."""
    if not (math.isfinite(vx) and math.isfinite(vy)) or not duration_s >= 0:
        raise ValueError(f"setpoint ({vx!r}, {vy!r}) for {duration_s!r} s is not valid")
    cfg = config or cp.BusConfig()
    n = max(1, int(round(duration_s * rate_hz)))
    return _send_counted(bus, cfg, cp.Function.SETPOINT, "setpoint", n, rate_hz, sleep,
                         state_file,
                         lambda alive: cp.Setpoint(cfg.controller, alive, 0, vx, vy))


def _send_counted(bus: can.BusABC, cfg: cp.BusConfig, function: cp.Function, key: str,
                  n: int, rate_hz: float, sleep: Callable[[float], None],
                  state_file: Path | None, frame: Callable[[int], object]) -> int:
    """Send ``frame(alive)`` ``n`` times at ``rate_hz``, the alive counter carried on from
    the last call of this kind (``state_file``, so that separate commands are not seen as
    repeats by the controller's E2E check); returns ``n``."""
    state_file = state_file or default_state_file()
    counters = _counters(state_file)
    fid = cp.frame_id(cfg, function, cfg.controller)
    start = int(counters.get(key, 0)) % 16     # the alive counter of the last call
    for k in range(n):
        data = cp.encode_payload(frame((start + k) % 16))
        bus.send(can.Message(arbitration_id=fid, is_extended_id=False, data=data,
                             dlc=len(data)))
        if k + 1 < n:
            sleep(1.0 / rate_hz)
    counters[key] = (start + n) % 16
    try:
        state_file.write_text(json.dumps(counters))
    except OSError:
        pass
    return n


def send_target(bus: can.BusABC, x: float, y: float, speed: float = 0.0,
                config: cp.BusConfig | None = None, state_file: Path | None = None,
                repeats: int = 3, rate_hz: float = SETPOINT_RATE_HZ,
                sleep: Callable[[float], None] = time.sleep) -> int:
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
                         lambda alive: cp.TargetPoint(cfg.controller, alive, speed, x, y))


TELEOP_HELP = "arrows: velocity, space: stop, q: quit"


def teleop_loop(bus: can.BusABC, read_key: Callable[[], str], show: Callable[[str], None],
                step: float = 0.05, vmax: float = 0.5, rate_hz: float = SETPOINT_RATE_HZ,
                sleep: Callable[[float], None] = time.sleep,
                state_file: Path | None = None, config: cp.BusConfig | None = None) -> int:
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
            sent += send_setpoints(bus, vx, vy, 0.0, config, state_file)
            sleep(1.0 / rate_hz)
    finally:
        show("stop: vx +0.00 m/s  vy +0.00 m/s  speed 0.00 m/s")
        sent += send_setpoints(bus, 0.0, 0.0, 0.0, config, state_file)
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
