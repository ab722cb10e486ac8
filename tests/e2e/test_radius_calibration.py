"""The radius calibration as deployed: a recorded roll over CAN gives the plant's radius."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from can_protocol.recording import open_recorder
from firmware_py.control.registry import load_controller_config
from firmware_py.runtime.calibrate import calibrate_from_trace
from hil_bench.hil.run import run_hil
from hil_bench.scenario import load_scenario, scenario_path


@pytest.mark.slow
def test_calibration_roll_over_the_bus_recovers_the_plant_radius(tmp_path: Path) -> None:
    roll = load_scenario(scenario_path("radius_roll"))
    trace = tmp_path / "roll.log"
    recorder = open_recorder(trace)
    try:
        res = run_hil(roll, noise=True, seed=3, listener=recorder)
    finally:
        recorder.stop()
    assert res.final_state == "running"
    tape = round(float(np.hypot(*(res.y[-1, 0:2] - res.y[0, 0:2]))), 3)  # read to 1 mm
    # calibrate the controller of the demo, whose model radius is the design 0.20 m
    config = load_controller_config(scenario_path("hil_demo"))
    cal, imu = calibrate_from_trace(config, trace, tape, distance_std_m=0.001)
    R_true = roll.plant.params.R
    used = config.model.R * config.estimator.rolling_radius_scale
    print(f"\ncalibration roll over CAN: {tape:.3f} m taped, {cal.dead_reckoned_distance_m:.3f} m "
          f"dead-reckoned with R = {used:.5f}: radius {cal.radius_m:.5f} m "
          f"(plant {R_true}), scale {cal.scale:.5f} +- {cal.scale_std:.5f}")
    assert tape > 1.0
    assert cal.radius_m == pytest.approx(R_true, rel=2e-3)
    assert not imu.rejected and imu.unpaired_accel == 0
