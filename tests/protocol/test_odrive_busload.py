"""ODrive bus load: the schedule counted by hand against ``odrive_busload`` and the CLI."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from can_protocol.odrive_budget import lowest_standard_bitrate, odrive_busload


def test_robot_schedule_500hz_by_hand():
    # worst-case frame bits: DLC 0 55, 1 65, 2 75, 3 85, 4 95, 8 135
    per_period = 2 * 95 + 2 * 135 + 2 * 135            # torques, encoder estimates, IMU
    # heartbeats of both drives at 200 Hz (5 ms), the magnetometer at 50 Hz
    bits = (per_period * 500 + 2 * 135 * 200 + 135 * 50 + 2 * 135 * 10 + 2 * 85 * 10
            + 75 * 10 + 2 * 10 * (135 + 65 + 95 + 55))
    r = odrive_busload(500.0, "robot")
    assert r["worst_case_bits_per_s"] == pytest.approx(bits)
    assert r["worst_case_load"] == pytest.approx(bits / 1e6, abs=1e-6)
    assert r["fits_budget"] and r["lowest_standard_bitrate"] == 1_000_000


def test_hil_schedule_adds_step_frames():
    hil, robot = odrive_busload(500.0, "hil"), odrive_busload(500.0, "robot")
    assert hil["worst_case_bits_per_s"] - robot["worst_case_bits_per_s"] == pytest.approx(
        500 * (135 + 95))


def test_lowest_standard_bitrate():
    assert lowest_standard_bitrate(100_000) == 250_000
    assert lowest_standard_bitrate(2e6) is None


def test_cli_drives_option():
    out = subprocess.run([sys.executable, "-m", "can_protocol.cli", "busload", "--rate", "1000",
                          "--drives", "odrive"], capture_output=True, text=True, check=True)
    r = json.loads(out.stdout)
    assert r["drives"] == "odrive" and not r["fits_budget"]
