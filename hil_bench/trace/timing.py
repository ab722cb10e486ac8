"""The time base of a real-time recording, and each torque command's delay after the
sensor frame before it.

A recording in one time base has non-decreasing stamps over both directions; the
controller's trace then shows, for each torque command it sent, how long after the last
sensor frame (encoder or IMU) it received the command went out:
``delay_k = t(torque_k) - t(last sensor frame before torque_k)``.

A controller sends a torque every period whether or not a sensor frame came (zero torque
too, before it runs and after the sensors stop), so a delay also grows while no sensor
frame arrives. The *reactions* are the delays of the commands that answer new data: each
torque command with a sensor frame received after the previous torque command, delayed
from the last such frame (the age of the newest reading when the command left).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from can_protocol import BusConfig
from can_protocol.ids import Function, split_frame_id
from hil_bench.trace.frames import DIR_RX, DIR_TX, Trace

__all__ = ["TraceTiming", "command_timing"]

_SENSORS = (Function.ENCODER, Function.IMU_GYRO, Function.IMU_ACCEL, Function.IMU_MAG)


@dataclass(frozen=True)
class TraceTiming:
    """``sent`` / ``received`` frame counts, ``first`` / ``last`` stamp, ``backwards``
    (stamps smaller than the one before), ``delays_s`` (one per torque command with a
    sensor frame before it), ``orphans`` (torque commands before any sensor frame) and
    ``reactions_s`` (the delays of the commands with a sensor frame since the command
    before them, module docstring)."""

    sent: int
    received: int
    first: float
    last: float
    backwards: int
    delays_s: np.ndarray
    orphans: int
    reactions_s: np.ndarray

    def percentile_us(self, q: float, reactions: bool = False) -> float:
        """The ``q``-th percentile of the delays (or of the reactions) [us]; nan if none."""
        values = self.reactions_s if reactions else self.delays_s
        if values.size == 0:
            return float("nan")
        return float(np.percentile(values, q) * 1e6)

    def as_dict(self) -> dict:
        """Plain numbers (JSON)."""
        return {"sent": self.sent, "received": self.received, "first": self.first,
                "last": self.last, "backwards": self.backwards, "orphans": self.orphans,
                "commands": int(self.delays_s.size),
                "delay_p50_us": self.percentile_us(50), "delay_p99_us": self.percentile_us(99),
                "delay_min_us": float(self.delays_s.min() * 1e6) if self.delays_s.size else None,
                "delay_max_us": float(self.delays_s.max() * 1e6) if self.delays_s.size else None,
                "reactions": int(self.reactions_s.size),
                "reaction_p50_us": self.percentile_us(50, reactions=True),
                "reaction_p99_us": self.percentile_us(99, reactions=True),
                "reaction_max_us": (float(self.reactions_s.max() * 1e6)
                                    if self.reactions_s.size else None)}


def command_timing(trace: Trace, bus: BusConfig | None = None) -> TraceTiming:
    """Time base and command-after-sensor delays of a controller's recording."""
    bus = bus or BusConfig()
    t = np.asarray(trace.t, dtype=float)
    if t.size == 0:
        raise ValueError("the trace holds no frames")
    functions = [split_frame_id(bus, int(i)) for i in trace.arbitration_id]
    sensor = np.array([f is not None and f[0] in _SENSORS for f in functions])
    torque = np.array([f is not None and f[0] == Function.TORQUE_CMD for f in functions])
    rx = trace.direction == DIR_RX
    tx = trace.direction == DIR_TX
    sensor_rx = np.flatnonzero(sensor & rx)
    torque_tx = np.flatnonzero(torque & tx)
    # index of the last received sensor frame before each torque command (file order)
    before = np.searchsorted(sensor_rx, torque_tx) - 1
    has = before >= 0
    delays = t[torque_tx[has]] - t[sensor_rx[before[has]]]
    # a reaction: the last sensor frame before this command is not the one before the
    # previous command (a new frame came in between)
    answered = before[has]
    new = np.ones(answered.size, dtype=bool)
    new[1:] = answered[1:] != answered[:-1]
    return TraceTiming(sent=int(tx.sum()), received=int(rx.sum()), first=float(t[0]),
                       last=float(t[-1]), backwards=int(np.sum(np.diff(t) < 0)),
                       delays_s=delays, orphans=int((~has).sum()), reactions_s=delays[new])
