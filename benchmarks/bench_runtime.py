"""Runtime benchmarks, one JSON object per line ({"name", "p50_us", "p99_us", ...}).

* ``control_cycle``: one control period of the controller core, decode (4 sensor frames
  through the E2E receiver) -> estimate (EKF) -> law (ball_robot) -> limits -> encode
  (torques, status);
* ``loop_jitter_500hz`` / ``loop_jitter_1000hz``: the real-time loop's period jitter
  |actual period - T| and compute time, the controller running its law on the sensor
  frames of a recorded HIL run, handed to it on the wall clock by a replay bus (no second
  thread, so the figures are the loop's, not the GIL's);
* ``lockstep_500hz``: wall time per lock-step step of the whole HIL loop (emulator +
  controller + virtual bus), and the speed as a multiple of real time.

Numbers depend on the machine's load; run with nothing else busy for figures to quote.
Usage: ``python benchmarks/bench_runtime.py [--quick]``.
"""

from __future__ import annotations

import argparse
import json
import time

import can
import numpy as np

import can_protocol as cp
from firmware_py.runtime.core import ControllerCore
from firmware_py.runtime.lockstep import LockstepServer
from firmware_py.runtime.loop import run_realtime
from hil_bench.hil.run import run_hil
from hil_bench.hil.setup import scenario_with


def _line(name: str, samples_us: np.ndarray | None = None, **extra: float) -> None:
    row: dict[str, object] = {"name": name}
    if samples_us is not None:
        row.update(p50_us=round(float(np.percentile(samples_us, 50)), 2),
                   p99_us=round(float(np.percentile(samples_us, 99)), 2),
                   max_us=round(float(np.max(samples_us)), 2), n=int(samples_us.size))
    row.update({k: (round(v, 3) if isinstance(v, float) else v) for k, v in extra.items()})
    print(json.dumps(row), flush=True)


def controller_frames(seconds: float, scenario=None,
                      extra: frozenset = frozenset()) -> list[can.Message]:
    """The frames the controller received in a lock-step HIL run of ``scenario`` (default
    the demo's), in bus order (sensor, motor status, arm and step frames, and the
    functions in ``extra``)."""
    scenario = scenario if scenario is not None else scenario_with({})
    res = run_hil(scenario, duration_s=seconds, noise=True, keep_frames=True)
    bus = cp.BusConfig()
    to_controller = {cp.Function.IMU_GYRO, cp.Function.IMU_ACCEL, cp.Function.ENCODER,
                     cp.Function.MOTOR_STATUS, cp.Function.STEP, cp.Function.ARM_CMD, *extra}
    out = []
    for m in res.frames:
        split = cp.split_frame_id(bus, m.arbitration_id)
        if split is None or split[0] not in to_controller:
            continue
        if split[0] == cp.Function.ARM_CMD and split[1] != bus.controller:
            continue
        out.append(m)
    return out


def control_cycle_samples(frames: list[can.Message]) -> np.ndarray:
    """Replay ``frames`` (:func:`controller_frames`) into a fresh core and time each period,
    handle(sensor frames) + tick [us]; the first tenth (start-up) left out."""
    return control_cycle_run(frames)[0]


def control_cycle_run(frames: list[can.Message]) -> tuple[np.ndarray, float]:
    """:func:`control_cycle_samples` and the CPU time of the replay per period [us]."""
    scenario = scenario_with({})
    core = ControllerCore(scenario.controller)
    server = LockstepServer(core)
    step_id = cp.frame_id(core.bus, cp.Function.STEP, core.bus.bench)
    samples = []
    cpu0 = time.process_time()
    t0 = time.perf_counter()
    for m in frames:
        is_step = m.arbitration_id == step_id
        server.feed(m)
        if is_step:
            now = time.perf_counter()
            samples.append((now - t0) * 1e6)
            t0 = time.perf_counter()
    cpu_us = (time.process_time() - cpu0) / max(len(samples), 1) * 1e6
    assert core.state == "running", core.fault_reason
    arr = np.array(samples)
    return arr[len(arr) // 10:], cpu_us


def bench_control_cycle(seconds: float) -> None:
    """Replay the frames the controller received in a lock-step HIL run into a fresh core
    and time each period: handle(sensor frames) + tick."""
    scenario = scenario_with({})
    _line("control_cycle", control_cycle_samples(controller_frames(seconds)),
          estimator=scenario.runtime.estimator, law=scenario.law.kind)


class ReplayBus(can.BusABC):
    """The robot's side without a second thread: recorded sensor frames of period k are
    handed out by ``recv`` from ``t0 + k T - lead`` on (wall clock), sends are dropped."""

    def __init__(self, steps: list[list[can.Message]], period_s: float, core: ControllerCore,
                 lead_s: float = 3e-4) -> None:
        super().__init__(channel="replay")
        self.steps, self.T, self.lead = steps, period_s, lead_s
        self.t0 = time.monotonic()
        self.k, self.i = 0, 0
        # the operator: arm as soon as the controller is ready (not at the recorded step,
        # which a loaded machine may deliver before the controller got there)
        self.core, self.armed = core, False
        self.tx = cp.Sender(core.bus, own_node=core.bus.bench)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        pass

    def _recv_internal(self, timeout: float | None):
        if not self.armed and self.core.state == "ready":
            self.armed = True
            return self.tx.arm_cmd(self.core.bus.controller, cp.ArmCommand.ARM), False
        while self.k < len(self.steps) and not self.steps[self.k]:
            self.k += 1
        if self.k >= len(self.steps):
            time.sleep(timeout or 0.0)
            return None, False
        due = self.t0 + self.k * self.T - self.lead
        wait = due - time.monotonic()
        if wait > 0.0:
            if timeout is not None and timeout < wait:
                time.sleep(timeout)
                return None, False
            time.sleep(wait)
        msg = self.steps[self.k][self.i]
        self.i += 1
        if self.i >= len(self.steps[self.k]):
            self.k, self.i = self.k + 1, 0
        return msg, False


def _controller_steps(scenario, seconds: float) -> list[list[can.Message]]:
    """The frames the controller received per period in a lock-step run (step frames out)."""
    res = run_hil(scenario, duration_s=seconds, noise=True, keep_frames=True)
    bus = cp.BusConfig()
    wanted = {cp.Function.IMU_GYRO, cp.Function.IMU_ACCEL, cp.Function.ENCODER,
              cp.Function.MOTOR_STATUS}
    steps: list[list[can.Message]] = [[]]
    for m in res.frames:
        split = cp.split_frame_id(bus, m.arbitration_id)
        if split is None:
            continue
        if split == (cp.Function.STEP, bus.bench):
            steps.append([])
        elif split[0] in wanted:
            steps[-1].append(m)
    return steps           # steps[k]: the frames sent before step frame k


def bench_jitter(rate_hz: float, seconds: float) -> None:
    scenario = scenario_with({
        # thresholds relaxed so that a loaded machine does not stop the law mid-measurement
        "runtime": {"rate_hz": rate_hz, "timing": "realtime", "stale_periods": 50,
                    "overrun_limit": 10**6},
        "sim": {"control_hz": rate_hz},
    })
    steps = _controller_steps(scenario, seconds)
    core = ControllerCore(scenario.controller)
    bus = ReplayBus(steps, core.dt, core)
    s = run_realtime(core, bus, core.dt, duration_s=seconds)
    bus.shutdown()
    print(json.dumps({"name": f"loop_jitter_{int(rate_hz)}hz", "p50_us": round(s.jitter_p50_us, 1),
                      "p99_us": round(s.jitter_p99_us, 1), "max_us": round(s.jitter_max_us, 1),
                      "compute_p50_us": round(s.compute_p50_us, 1),
                      "compute_p99_us": round(s.compute_p99_us, 1),
                      "overruns": s.overruns, "missed": s.missed, "ticks": s.ticks,
                      "final_state": core.state, "fault_reason": core.fault_reason}),
          flush=True)


def lockstep_row(seconds: float) -> dict[str, object]:
    """One lock-step HIL run of the demo scenario: wall time per step [us] (p50, p99,
    max), the speed as a multiple of real time and the per-step share of each part."""
    scenario = scenario_with({})
    res = run_hil(scenario, duration_s=seconds, noise=True)
    steps = max(len(res.step_wall_s), 1)
    samples = res.step_wall_s * 1e6
    row: dict[str, object] = {
        "p50_us": float(np.percentile(samples, 50)), "p99_us": float(np.percentile(samples, 99)),
        "max_us": float(np.max(samples)), "n": int(samples.size),
        "mean_us": float(np.mean(samples)), "realtime_factor": res.realtime_factor,
        "realtime_factor_cpu": res.realtime_factor_cpu, "simulated_s": float(res.t[-1]),
        "wall_s": res.wall_s, "cpu_s": res.cpu_s}
    row.update({f"{k[:-2]}_us_per_step": v / steps * 1e6 for k, v in res.parts_s.items()})
    return row


def bench_lockstep(seconds: float) -> None:
    row = lockstep_row(seconds)
    print(json.dumps({"name": "lockstep_500hz",
                      **{k: (round(v, 3) if isinstance(v, float) else v)
                         for k, v in row.items()}}), flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short runs (smoke test)")
    args = parser.parse_args()
    bench_control_cycle(2.0 if args.quick else 10.0)
    bench_lockstep(2.0 if args.quick else 20.0)
    for rate in (500.0, 1000.0):
        bench_jitter(rate, 1.0 if args.quick else 5.0)


if __name__ == "__main__":
    main()
