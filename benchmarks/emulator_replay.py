"""The emulator's share of a lock-step step alone, replayed: one JSON line.

One lock-step run of the demo scenario (noise on) records, per step, the frames the
controller answers with; fresh emulators then replay it: per step ``LockstepBench.begin``
(integrate, sensor and status frames, step frame) and ``receive`` of the recorded answers,
timed together with the garbage collector off. The emulator is deterministic, so every
replay sees the same inputs; the line carries a digest of the emulator's frames (id,
payload, timestamp) and final plant state, equal between checkouts that put out the same
bits. It uses only what older commits have too, so it runs against another checkout with
that checkout first on ``PYTHONPATH``. Usage:
``python benchmarks/emulator_replay.py [--seconds S] [--rounds N]``.
"""

from __future__ import annotations

import argparse
import gc
import hashlib
import json
import time

import numpy as np

from firmware_py.runtime.core import ControllerCore
from firmware_py.runtime.lockstep import LockstepServer
from firmware_py.runtime.loop import send_frames
from hil_bench.emulator.core import EmulatorCore
from hil_bench.emulator.lockstep import LockstepBench
from hil_bench.hil.setup import initial_state, scenario_with


class _Collect:
    """A bus stand-in that keeps what is sent."""

    def __init__(self) -> None:
        self.sent: list = []

    def send(self, msg) -> None:
        self.sent.append(msg)


def record(seconds: float) -> tuple[list[list], object]:
    """The controller's answers of each step of one run, and the scenario."""
    scenario = scenario_with({})
    ctrl = ControllerCore(scenario.controller)
    emu = EmulatorCore(scenario, y0=initial_state(scenario, ctrl.law), noise=True, seed=1)
    server, bench = LockstepServer(ctrl), LockstepBench(emu)
    steps: list[list] = []
    k = 0
    while not (emu.t_release is not None and emu.plant_time >= seconds - 1e-9):
        answers = _Collect()
        for frame in bench.begin(k):
            out = server.feed(frame)
            if out:
                send_frames(ctrl, answers, out, server.t_k)
        steps.append(answers.sent)
        for msg in answers.sent:
            bench.receive(msg)
        k += 1
    return steps, (scenario, initial_state(scenario, ctrl.law))


def replay(steps: list[list], scenario, y0) -> tuple[np.ndarray, str]:
    """Per-step wall time [us] of one replay and the digest of its output."""
    emu = EmulatorCore(scenario, y0=y0, noise=True, seed=1)
    bench = LockstepBench(emu)
    h = hashlib.sha256()
    samples = np.empty(len(steps))
    clock = time.perf_counter
    gc.disable()
    try:
        for k, answers in enumerate(steps):
            t0 = clock()
            frames = bench.begin(k)
            for msg in answers:
                bench.receive(msg)
            samples[k] = clock() - t0
            for f in frames:
                h.update(f.arbitration_id.to_bytes(4, "little") + bytes(f.data)
                         + float(f.timestamp).hex().encode())
    finally:
        gc.enable()
    h.update(emu.plant.y.tobytes())
    return samples * 1e6, h.hexdigest()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="plant time of the run")
    parser.add_argument("--rounds", type=int, default=5, help="replays (the best p50 is kept)")
    args = parser.parse_args()
    steps, (scenario, y0) = record(args.seconds)
    p50s, means, digests = [], [], set()
    for _ in range(args.rounds):
        us, digest = replay(steps, scenario, y0)
        p50s.append(float(np.percentile(us, 50)))
        means.append(float(np.mean(us)))
        digests.add(digest)
    print(json.dumps({"name": "emulator_replay", "steps": len(steps),
                      "p50_us": round(min(p50s), 2), "p50_us_rounds": [round(v, 2) for v in p50s],
                      "mean_us_rounds": [round(v, 2) for v in means],
                      "digest": digests.pop()[:16] if len(digests) == 1 else "unsteady"}))


if __name__ == "__main__":
    main()
