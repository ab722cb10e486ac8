"""A scripted operator on the bus for the HIL runs: ``Setpoint`` frames from a script.

``ScriptedOperator(script)`` is the ``operator`` of :func:`hil_bench.hil.run.run_hil`:
at each lock-step step it asks ``script(plant_time) -> (vx, vy) | To(x, y, speed) | None``
and, at most at ``rate_hz`` (the DBC's allowance, 20 Hz), sends the velocity setpoint or the
target point (``hil_bench.sim.operator.To``) as the bench / operator node, E2E-protected
like every command. None sends nothing, so the controller's setpoint timeout can run out.

``load_operator_script(path)`` reads a script from a CSV file (``hil-bench demo
--operator FILE``), header ``t,kind,x,y,speed``, one row per command from its time on:
``velocity`` (x, y = vx, vy [m/s], sent at 20 Hz until the next row), ``target`` (the point
x, y [m] at ``speed`` [m/s], 0 = the limit; sent 3 times 50 ms apart, as ``firmware-py
command drive --to``) or ``stop`` (nothing sent: the setpoint timeout brakes the robot).
``#`` lines are comments; ``speed`` may be left empty.
"""

from __future__ import annotations

import bisect
import csv
import math
from pathlib import Path

import can

import can_protocol as cp
from firmware_py.config.typed import ConfigError
from firmware_py.runtime.operator import SETPOINT_RATE_HZ
from hil_bench.sim.operator import Script, To

__all__ = ["ScriptedOperator", "load_operator_script"]

_KINDS = ("velocity", "target", "stop")
_TARGET_REPEATS = 3


class ScriptedOperator:
    """Setpoint frames from ``script`` (module docstring); ``sent`` counts them."""

    def __init__(self, script: Script,
                 bus: cp.BusConfig | None = None, rate_hz: float = SETPOINT_RATE_HZ) -> None:
        self.script, self.bus = script, bus or cp.BusConfig()
        self.tx = cp.Sender(self.bus, own_node=self.bus.bench)
        self.period = 1.0 / rate_hz
        self.next_t = 0.0
        self.sent = 0

    def __call__(self, t: float) -> list[can.Message]:
        if t + 1e-9 < self.next_t:
            return []
        sp = self.script(t)
        if sp is None:
            return []
        self.next_t = t + self.period
        self.sent += 1
        if isinstance(sp, To):
            return [self.tx.target_point(self.bus.controller, float(sp.x), float(sp.y),
                                         float(sp.speed), timestamp=t)]
        return [self.tx.setpoint(self.bus.controller, float(sp[0]), float(sp[1]), timestamp=t)]


def load_operator_script(path: str | Path) -> Script:
    """The script of an operator CSV file (module docstring). Raises :class:`ConfigError`
    naming the file and line of anything malformed."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"operator: cannot read {str(path)!r}: {exc.strerror}") from None
    lines = [(i + 1, ln) for i, ln in enumerate(text.splitlines())
             if ln.strip() and not ln.lstrip().startswith("#")]
    header = [h.strip().lower() for h in next(csv.reader([lines[0][1]]))] if lines else []
    if header not in (["t", "kind", "x", "y"], ["t", "kind", "x", "y", "speed"]):
        raise ConfigError(f"operator: {path}: header must be 't,kind,x,y[,speed]'")
    rows: list[tuple[float, str, float, float, float]] = []
    for lineno, ln in lines[1:]:
        cells = [c.strip() for c in next(csv.reader([ln]))]
        where = f"operator: {path}:{lineno}"
        if len(cells) not in (4, 5) or cells[1].lower() not in _KINDS:
            raise ConfigError(f"{where}: expected t, one of {'/'.join(_KINDS)}, x, y[, speed]; "
                              f"got {ln!r}")
        try:
            t, x, y = float(cells[0]), float(cells[2] or 0), float(cells[3] or 0)
            speed = float(cells[4]) if len(cells) == 5 and cells[4] else 0.0
        except ValueError:
            raise ConfigError(f"{where}: not a number in {ln!r}") from None
        if not all(math.isfinite(v) for v in (t, x, y, speed)) or t < 0 or speed < 0:
            raise ConfigError(f"{where}: t >= 0 and finite values, speed >= 0, got {ln!r}")
        if rows and t <= rows[-1][0]:
            raise ConfigError(f"{where}: t must increase (previous {rows[-1][0]!r})")
        rows.append((t, cells[1].lower(), x, y, speed))
    if not rows:
        raise ConfigError(f"operator: {path}: no commands")
    times = [r[0] for r in rows]
    period = 1.0 / SETPOINT_RATE_HZ

    def script(t: float) -> tuple[float, float] | To | None:
        i = bisect.bisect_right(times, t + 1e-9) - 1
        if i < 0:
            return None
        t0, kind, x, y, speed = rows[i]
        if kind == "velocity":
            return x, y
        if kind == "target" and t - t0 < (_TARGET_REPEATS - 0.5) * period:
            return To(x, y, speed)
        return None

    return script
