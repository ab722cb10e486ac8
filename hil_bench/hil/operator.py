"""A scripted operator on the bus for the HIL runs: ``Setpoint`` frames from a script.

``ScriptedOperator(script)`` is the ``operator`` of :func:`hil_bench.hil.run.run_hil`:
at each lock-step step it asks ``script(plant_time) -> (vx, vy) | To(x, y, speed) | None``
and, at most at ``rate_hz`` (the DBC's allowance, 20 Hz), sends the velocity setpoint or the
target point (``hil_bench.sim.operator.To``) as the bench / operator node, E2E-protected
like every command. None sends nothing, so the controller's setpoint timeout can run out.
"""

from __future__ import annotations

import can

import can_protocol as cp
from firmware_py.runtime.operator import SETPOINT_RATE_HZ
from hil_bench.sim.operator import Script, To

__all__ = ["ScriptedOperator"]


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
