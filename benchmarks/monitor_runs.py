"""HIL runs with and without the console attached to the bus (shared by
``benchmarks/bench_monitor.py`` and ``tests/monitor/test_passive.py``).

The console attaches as it does on the robot: its own bus handle on the run's channel,
read by a python-can Notifier thread into the model.
"""

from __future__ import annotations

import hashlib
import uuid

import can

from firmware_py.monitor.listener import ModelListener
from firmware_py.monitor.model import BusModel
from firmware_py.runtime.bus import make_bus
from hil_bench.hil.run import run_hil
from hil_bench.hil.setup import default_scenario


def digest(frames: list[can.Message], with_time: bool = True) -> str:
    """SHA-256 of the frames in order: id, DLC, payload (and the stamp as float.hex)."""
    h = hashlib.sha256()
    for m in frames:
        h.update(m.arbitration_id.to_bytes(2, "little") + bytes([m.dlc]) + bytes(m.data))
        if with_time:
            h.update(float(m.timestamp).hex().encode())
    return h.hexdigest()


def run(seconds: float, monitor: bool, realtime: bool = False, scenario=None):
    """One HIL run; returns (result, the console's model or None)."""
    chan = f"mon-{uuid.uuid4().hex[:8]}"
    bus = notifier = model = None
    if monitor:
        model = BusModel()
        bus = make_bus("virtual", chan)
        listener = ModelListener(model)
        notifier = can.Notifier(bus, [listener], timeout=0.05)
    try:
        res = run_hil(scenario or default_scenario(), duration_s=seconds, noise=True,
                      realtime=realtime, channel=chan, keep_frames=True)
    finally:
        if notifier is not None:
            notifier.stop()
            while (msg := bus.recv(timeout=0.0)) is not None:    # still queued at the end
                listener.on_message_received(msg)
            bus.shutdown()
    return res, model
