"""Shared pieces of the console's tests: the screen as text, a recorded run."""

from __future__ import annotations

from pathlib import Path

import can
from rich.console import Console
from textual.widgets import Label, Static

from hil_bench.emulator.config import FaultEvent, FaultsConfig
from hil_bench.hil.run import run_hil
from hil_bench.hil.setup import default_scenario

#: per fault kind of the emulator's list: the stream it acts on (as tests/e2e/test_faults)
FAULT_TARGETS = {"drop_stream": "imu", "corrupt_crc": "imu", "freeze_counter": "encoder",
                 "drop_frames": "imu", "delay_frames": "imu", "nan_value": "imu",
                 "out_of_range": "encoder", "stop_answering": "all"}
ONSET = 0.5


def screen_text(app) -> str:
    """The text of every Static and Label of the console, as the terminal shows it."""
    console = Console(width=200, record=True, file=open("/dev/null", "w"))  # noqa: SIM115
    parts = []
    for w in app.query(Static):
        content = w.content
        if isinstance(w, Label) or isinstance(content, str):
            parts.append(str(content))
        else:
            console.print(content)
            parts.append(console.export_text(clear=True))
    return "\n".join(parts)


def fault_run(kind: str, listener: can.Listener | None = None, channel: str | None = None,
              keep_frames: bool = False):
    """A lock-step HIL run of the demo scenario with ``kind`` injected at ONSET."""
    faults = FaultsConfig(events=(FaultEvent(kind=kind, target=FAULT_TARGETS[kind],
                                             start_s=ONSET),), seed=3)
    return run_hil(default_scenario(), duration_s=ONSET + 0.1, noise=True, faults=faults,
                   listener=listener, channel=channel, keep_frames=keep_frames)


def record(frames: list[can.Message], path: Path) -> Path:
    """Write frames to a python-can log file (the format by suffix)."""
    with can.Logger(str(path)) as log:
        for m in frames:
            log.on_message_received(m)
    return path


def synthetic_trace(path: Path, seconds: float = 1.0, fault_at: float = 0.8) -> int:
    """A 500 Hz run written as a python-can log: sensors, torques, heartbeats, status at
    10 Hz; the IMU falls silent 20 ms before ``fault_at``, where the controller reports
    SENSOR_STALE (IMU_GYRO); one IMU frame has a bad CRC. Returns the frame count."""
    import can_protocol as cp

    cfg = cp.BusConfig()
    imu, ctrl = cp.Sender(cfg, own_node=cfg.imu), cp.Sender(cfg, own_node=cfg.controller)
    motors = [cp.Sender(cfg, own_node=n) for n in cfg.motors]
    frames = []
    for k in range(int(round(seconds / 0.002))):
        t = k * 0.002
        out = []
        if t < fault_at - 0.02:
            out += [imu.imu_gyro(0.1, 0.2, 0.3), imu.imu_accel(0.0, 0.0, 9.81)]
            if k == 100:
                out[0].data[0] ^= 0xFF
        for j, node in enumerate(cfg.motors):
            out.append(motors[j].encoder(node, 0.01 * j + 0.001 * k, 0.1))
        running = t < fault_at
        for j, node in enumerate(cfg.motors):
            out.append(ctrl.torque_cmd(node, 0.2 * (1 - 2 * j) if running else 0.0,
                                       cp.TorqueMode.TORQUE if running else cp.TorqueMode.IDLE))
        if k % 10 == 0:
            for j, node in enumerate(cfg.motors):
                out.append(motors[j].motor_status(
                    node, cp.MotorState.ARMED if running else cp.MotorState.DISARMED,
                    cp.MotorFault.NONE, 0.2 * (1 - 2 * j) if running else 0.0, 1.0, 24.0))
        if k % 50 == 0 or abs(t - fault_at) < 1e-9:
            state = cp.ControllerState.RUNNING if running else cp.ControllerState.FAULT
            reason = cp.FaultReason.NONE if running else cp.FaultReason.SENSOR_STALE
            detail = 0 if running else int(cp.Function.IMU_GYRO)
            out.append(ctrl.controller_status(state, reason, detail))
            out.append(ctrl.controller_timing(60, 120, 150, 30))
        for m in out:
            m.timestamp = 1000.0 + t
        frames += out
    record(frames, path)
    return len(frames)


def wait_for_frames(listener, count: int, timeout_s: float = 30.0) -> None:
    """Block until the listener's model has taken ``count`` frames: the Notifier's thread
    reads the virtual bus behind a lock-step run that sends far faster than real time, and
    ``Notifier.stop`` does not drain what is still queued."""
    import time

    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        with listener.lock:
            if listener.model.frames >= count:
                return
        time.sleep(0.01)
    with listener.lock:
        got = listener.model.frames
    raise AssertionError(f"the monitor took {got} of {count} frames within {timeout_s} s")
