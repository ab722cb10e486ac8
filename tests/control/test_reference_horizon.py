"""The rolling reference is tabulated over a finite span and says so beyond it."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from firmware_py.control.interface import FAULT_NONFINITE
from firmware_py.control.reference import RollingReference
from firmware_py.control.registry import load_controller_config, make_law

SCENARIOS = Path(__file__).resolve().parents[2] / "hil_bench" / "scenarios"


def test_reference_is_finite_inside_and_nan_beyond_its_table() -> None:
    ref = RollingReference(0.2, duration_s=2.0)
    assert np.all(np.isfinite(ref.at(0.5 * ref.t_end)))
    assert np.all(np.isfinite(ref.at(ref.t_end)))
    assert np.all(np.isnan(ref.at(ref.t_end + 1e-3)))
    assert np.all(np.isnan(ref.at(-1e-3)))


def test_paper_ball_law_faults_instead_of_tracking_past_the_reference() -> None:
    config = load_controller_config(SCENARIOS / "ball_paper.toml")
    law = make_law(config, 0.002)
    z = law.reset()
    t_past = law.reference.t_end + 1.0
    meas = np.zeros(12)
    meas[:5] = law.reference.at(law.reference.t_end)[:5]
    tau, z_new, diag = law.step(t_past, meas, z)
    assert diag[0] == FAULT_NONFINITE
    assert np.all(tau == 0.0)
    assert not any(math.isnan(v) for v in z_new)
