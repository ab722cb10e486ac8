"""``firmware-py calibrate-radius`` on recorded traces: reading, pairing, errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import can_protocol as cp
from can_protocol.recording import open_recorder
from firmware_py.cli import main
from firmware_py.runtime.imu_trace import read_imu_trace
from hil_bench.scenario import scenario_path

from .helpers import TRUE_R, imu_samples

CONFIG = str(scenario_path("hil_demo"))  # model R = 0.20 m, default IMU datasheet


def write_roll(path: Path, seed: int = 7, corrupt: bool = False, duration: float = 10.0,
               t0: float = 1_700_000_000.0) -> float:
    """A kinematic roll as the IMU's frames in a candump -L log; returns the true distance."""
    samples, pos = imu_samples(seed, duration=duration)
    tx = cp.Sender(cp.BusConfig(), own_node=cp.BusConfig().imu)
    rec = open_recorder(path)
    try:
        for k, s in enumerate(samples):
            ts = t0 + s.t
            gyro = tx.imu_gyro(*s.gyro, timestamp=ts)
            if corrupt and k == 100:
                gyro.data[0] ^= 0xFF            # CRC broken: rejected, its accel unpaired
            rec.on_message_received(gyro)
            if corrupt and k == 200:
                continue                         # accel frame lost
            rec.on_message_received(tx.imu_accel(*s.accel, timestamp=ts + 1e-4))
    finally:
        rec.stop()
    return float(np.hypot(*(pos[-1] - pos[0])))


def test_trace_reader_pairs_frames_and_counts_what_it_leaves_out(tmp_path: Path) -> None:
    path = tmp_path / "roll.log"
    write_roll(path, corrupt=True, duration=1.0)
    imu = read_imu_trace(path, cp.BusConfig())
    assert len(imu.samples) == 500 - 2
    assert imu.rejected == {"crc": 1}
    assert imu.unpaired_accel == 1
    window = read_imu_trace(path, cp.BusConfig(), start_s=0.2, end_s=0.6)
    assert 0.2 <= window.samples[0].t and window.samples[-1].t <= 0.6
    assert len(window.samples) == pytest.approx(200, abs=2)


def test_cli_prints_the_scale_of_a_recorded_roll(tmp_path: Path, capsys) -> None:
    path = tmp_path / "roll.log"
    distance = write_roll(path, corrupt=True)
    assert main(["calibrate-radius", "--config", CONFIG, "--trace", str(path),
                 "--distance", f"{distance:.4f}"]) == 0
    captured = capsys.readouterr()
    report = json.loads(captured.out)
    assert report["radius_m"] == pytest.approx(TRUE_R, rel=3e-3)
    assert report["rejected_imu_frames"] == {"crc": 1}
    assert report["unpaired_accel_frames"] == 1
    assert f"rolling_radius_scale = {report['scale']:.5f}" in captured.err


def test_cli_refuses_a_short_roll_and_reports_missing_files(tmp_path: Path, capsys) -> None:
    path = tmp_path / "roll.log"
    write_roll(path, duration=1.5)    # rest, ramp, half a second: about 0.15 m
    assert main(["calibrate-radius", "--config", CONFIG, "--trace", str(path),
                 "--distance", "0.15"]) == 1
    assert "too short" in capsys.readouterr().err
    assert main(["calibrate-radius", "--config", CONFIG, "--trace",
                 str(tmp_path / "missing.log"), "--distance", "2"]) == 2
    assert "trace not found" in capsys.readouterr().err
    empty = tmp_path / "empty.log"
    empty.write_text("")
    assert main(["calibrate-radius", "--config", CONFIG, "--trace", str(empty),
                 "--distance", "2"]) == 1
    assert "0 IMU samples" in capsys.readouterr().err
