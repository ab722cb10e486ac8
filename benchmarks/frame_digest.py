"""Digests of what the runtime puts out, one JSON line per case: the frames of HIL runs
and of a scripted frame sequence, and the log records of both.

Each line is ``{"name", "frames", "frames_sha256", "logs", "logs_sha256",
"result_sha256", "reference_sha256"}``: ``frames_sha256`` covers every frame on the bus in
order (id, extended flag, DLC, payload, timestamp as ``float.hex``), ``logs_sha256`` every
record of the ``firmware_py`` and ``hil_bench`` loggers (name, level, message),
``result_sha256`` the sampled arrays of a HIL run (time, plant state, measured state,
commanded and applied torques, states), ``reference_sha256`` the bench's samples of the
law's reference (kept apart: the ball-robot law's circle reference has been evaluated in
closed form since ``b13defe``, which moved its samples by up to 3.6e-12 in the demo and
no frame, log or torque).
``--arrays DIR`` also writes each case's reference samples to ``DIR/NAME_ref.npy``, so a
difference there can be measured, not only seen.

The cases: the demo scenario (noise on), one run per injected fault kind, a dead
controller (the drives' watchdog), a scripted sequence fed straight into a
controller core (arming, CRC and counter faults, unknown and extended ids, E-stop,
release, re-arm), and ``scenario:NAME``, a lock-step run of every shipped scenario the
controller process runs (``[scenario] system = "ball"``, each drive family's among them)
for ``--seconds`` of plant time, its frames and logs. Two checkouts that print the same
lines put out the same bits: ``benchmarks/compare_commits.py`` runs this script in both
and compares. The digests
depend on the machine's floating point (the plant's integration), so they are compared
between commits on one machine, never against numbers stored in the repository.

It uses only what every commit since the runtime split has (``run_hil``,
``ControllerCore``, ``LockstepServer``, ``Sender``), so the same file runs against an
older checkout. Usage: ``python benchmarks/frame_digest.py [--seconds S] [--only NAME]``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import logging
import math
from pathlib import Path

import can
import numpy as np

import can_protocol as cp
import hil_bench
from firmware_py.runtime.core import ControllerCore
from firmware_py.runtime.lockstep import LockstepServer
from hil_bench.emulator.config import FaultEvent, FaultsConfig
from hil_bench.hil.run import run_hil
from hil_bench.hil.setup import scenario_with

#: (name, fault event or None, plant time the controller dies at or None)
HIL_CASES: tuple[tuple[str, FaultEvent | None, float | None], ...] = (
    ("demo", None, None),
    ("drop_stream_imu", FaultEvent(kind="drop_stream", target="imu", start_s=1.0), None),
    ("corrupt_crc_encoder", FaultEvent(kind="corrupt_crc", target="encoder", start_s=1.0),
     None),
    ("freeze_counter_imu", FaultEvent(kind="freeze_counter", target="imu", start_s=1.0), None),
    ("drop_frames_imu", FaultEvent(kind="drop_frames", target="imu", start_s=0.5,
                                   fraction=0.3), None),
    ("delay_frames_encoder", FaultEvent(kind="delay_frames", target="encoder", start_s=1.0,
                                        duration_s=0.2, delay_s=0.004), None),
    ("nan_value_encoder", FaultEvent(kind="nan_value", target="encoder", start_s=1.0), None),
    ("out_of_range_imu", FaultEvent(kind="out_of_range", target="imu", start_s=1.0), None),
    ("stop_answering", FaultEvent(kind="stop_answering", start_s=1.0), None),
    ("dead_controller", None, 1.0),
)


class _Records(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.DEBUG)
        self.lines: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.lines.append(f"{record.name} {record.levelname} {record.getMessage()}")


class _Capture:
    """Every record of the project's loggers while in the ``with`` block."""

    names = ("firmware_py", "hil_bench")

    def __enter__(self) -> _Records:
        self.handler = _Records()
        self.saved = []
        for name in self.names:
            logger = logging.getLogger(name)
            self.saved.append((logger, logger.level, logger.propagate))
            logger.setLevel(logging.DEBUG)
            logger.propagate = False
            logger.addHandler(self.handler)
        return self.handler

    def __exit__(self, *exc: object) -> None:
        for logger, level, propagate in self.saved:
            logger.removeHandler(self.handler)
            logger.setLevel(level)
            logger.propagate = propagate


def frames_digest(frames: list[can.Message]) -> str:
    """sha256 over id, extended flag, DLC, payload and timestamp of each frame, in order."""
    h = hashlib.sha256()
    for m in frames:
        h.update(f"{m.arbitration_id:x} {int(m.is_extended_id)} {m.dlc} {bytes(m.data).hex()} "
                 f"{float(m.timestamp).hex()}\n".encode())
    return h.hexdigest()


def lines_digest(lines: list[str]) -> str:
    return hashlib.sha256("\n".join(lines).encode()).hexdigest()


def _row(name: str, frames: list[can.Message], logs: list[str], result: str = "") -> dict:
    return {"name": name, "frames": len(frames), "frames_sha256": frames_digest(frames),
            "logs": len(logs), "logs_sha256": lines_digest(logs), "result_sha256": result}


def hil_case(name: str, event: FaultEvent | None, kill_at: float | None, seconds: float,
             arrays: Path | None = None) -> dict:
    scenario = scenario_with({})
    faults = FaultsConfig(events=(event,), seed=3) if event is not None else None
    with _Capture() as logs:
        res = run_hil(scenario, duration_s=seconds, noise=True, seed=1, faults=faults,
                      keep_frames=True, kill_controller_at=kill_at)
    h = hashlib.sha256()
    for a in (res.t, res.y, res.meas, res.tau_cmd, res.tau_applied):
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    h.update(" ".join(res.states + [res.final_state, str(res.fault_reason)]).encode())
    ref = np.ascontiguousarray(res.ref, dtype=float)
    if arrays is not None:
        np.save(arrays / f"{name}_ref.npy", ref)
    row = _row(name, res.frames, logs.lines, h.hexdigest())
    row["reference_sha256"] = hashlib.sha256(ref.tobytes()).hexdigest()
    return row


def scripted_case(periods: int = 400) -> dict:
    """A controller core fed a fixed sequence by a script standing in for the robot."""
    scenario = scenario_with({})
    with _Capture() as logs:
        core = ControllerCore(scenario.controller)
        server = LockstepServer(core)
        bus = core.bus
        robot = cp.Sender(bus, own_node=bus.bench)
        frames_in: list[can.Message] = []
        frames_out: list[can.Message] = []
        for k in range(periods):
            t = k * core.dt
            s = math.sin(0.7 * t)
            batch = [robot.imu_gyro(0.01 * s, -0.02 * s, 0.003, timestamp=t),
                     robot.imu_accel(0.1 * s, -0.05, 9.81 + 0.01 * s, timestamp=t)]
            batch += [robot.encoder(n, 0.02 * s * (j + 1), 0.05 * s, timestamp=t)
                      for j, n in enumerate(bus.motors)]
            if k % 10 == 0:
                batch += [robot.motor_status(n, cp.MotorState.ARMED, cp.MotorFault.NONE,
                                             0.0, 0.0, 24.0, timestamp=t) for n in bus.motors]
            if k in (20, 150, 260, 330):       # arm, re-arm after the faults below
                batch.append(robot.arm_cmd(bus.controller, cp.ArmCommand.ARM, timestamp=t))
            if k in range(100, 104):           # corrupted CRC: an E2E fault
                bad = batch[0]
                bad.data[0] ^= 0x5A
            if k == 120:
                batch.append(robot.arm_cmd(bus.controller, cp.ArmCommand.CLEAR_FAULT,
                                           timestamp=t))
            if k == 180:                       # unknown id, extended id, remote frame
                batch.append(can.Message(arbitration_id=0x7F0, data=bytes(8), timestamp=t,
                                         is_extended_id=False))
                batch.append(can.Message(arbitration_id=0x12345, data=bytes(4), timestamp=t,
                                         is_extended_id=True))
                batch.append(can.Message(arbitration_id=0x20, is_remote_frame=True, dlc=0,
                                         timestamp=t, is_extended_id=False))
            if k == 200:                       # a repeated counter
                batch.append(batch[2])
            if k == 230:
                batch.append(robot.estop(cp.FaultReason.ESTOP, timestamp=t))
            if k == 250:
                batch.append(robot.arm_cmd(bus.controller, cp.ArmCommand.RELEASE_ESTOP,
                                           timestamp=t))
            if k in range(300, 306):           # the IMU goes silent: a stale-stream fault
                batch = batch[2:]
            if k == 380:
                batch.append(robot.arm_cmd(bus.controller, cp.ArmCommand.DISARM, timestamp=t))
            batch.append(robot.step(k, round(t * 1e6), timestamp=t))
            for m in batch:
                frames_in.append(m)
                out = server.feed(m)
                if out:
                    frames_out.extend(out)
        frames_out.extend(core.shutdown_frames(periods * core.dt))
    row = _row("scripted", frames_out, logs.lines)
    row["frames_in_sha256"] = frames_digest(frames_in)
    row["final_state"] = core.state
    return row


# the checkout under test's scenarios (this script also runs against other checkouts,
# which cannot load a scenario of a drive family they do not have)
SCENARIOS = Path(hil_bench.__file__).resolve().parent / "scenarios"


def robot_scenarios() -> list[Path]:
    """The shipped scenario files of the robot (those the controller process runs).

    Its own copy of ``firmware_py.runtime.precompile.shipped_configs``: this script runs
    against older checkouts too, whose copy of that function took the hoop's files."""
    import tomllib
    out = []
    for path in sorted(SCENARIOS.glob("*.toml")):
        with path.open("rb") as f:
            if tomllib.load(f).get("scenario", {}).get("system") == "ball":
                out.append(path)
    return out


def scenario_case(path: Path, seconds: float) -> dict:
    """A lock-step run of a shipped scenario file: its frames and logs."""
    from hil_bench.scenario import load_scenario
    scenario = load_scenario(path)
    with _Capture() as logs:
        res = run_hil(scenario, duration_s=min(seconds, scenario.scenario.duration_s),
                      noise=True, seed=1, keep_frames=True)
    return _row(f"scenario:{path.stem}", res.frames, logs.lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="plant time per HIL case")
    parser.add_argument("--only", default=None, help="run only the case of this name")
    parser.add_argument("--arrays", type=Path, default=None,
                        help="write each HIL case's reference samples here (NAME_ref.npy)")
    args = parser.parse_args()
    for name, event, kill_at in HIL_CASES:
        if args.only in (None, name):
            print(json.dumps(hil_case(name, event, kill_at, args.seconds, args.arrays)),
                  flush=True)
    if args.only in (None, "scripted"):
        print(json.dumps(scripted_case()), flush=True)
    for path in robot_scenarios():
        if args.only in (None, f"scenario:{path.stem}"):
            print(json.dumps(scenario_case(path, args.seconds)), flush=True)


if __name__ == "__main__":
    main()
