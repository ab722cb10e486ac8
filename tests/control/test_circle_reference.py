"""The circle in closed form (firmware_py.control.circle): the paper law's integrated table
to within integration error, the start row exactly, and no horizon."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from firmware_py.control.circle import CircleReference, circle_rotation
from firmware_py.control.reference import RollingReference
from firmware_py.control.registry import load_controller_config, make_law
from firmware_py.model.kinematics import chart_to_matrix, wrap_angle
from firmware_py.model.rotations import hat

SCENARIOS = Path(__file__).resolve().parents[2] / "hil_bench" / "scenarios"
STARTS = [(0.0, 0.0, 0.0, 0.0, 0.0), (0.3, -0.2, 0.5, 0.3, -1.0)]


def _diff(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = a - b
    d[2], d[4] = wrap_angle(d[2]), wrap_angle(d[4])
    return np.abs(d)


@pytest.mark.parametrize("x0", STARTS)
def test_closed_form_matches_the_integrated_table(x0) -> None:
    table = RollingReference(0.2, x0=x0, duration_s=120.0)
    closed = CircleReference(0.2, x0=x0)
    worst = np.zeros(15)
    for t in np.arange(0.0, table.t_end, 0.0731):
        worst = np.maximum(worst, _diff(table.at(t), closed.at(t)))
    assert worst[[0, 1, 5, 6, 10, 11]].max() < 1e-10    # m, m/s, m/s^2
    assert worst[[2, 3, 4, 7, 8, 9]].max() < 1e-8       # rad, rad/s
    assert worst[[12, 13, 14]].max() < 1e-7             # rad/s^2


@pytest.mark.parametrize("x0", STARTS)
def test_the_start_row_is_x0_itself(x0) -> None:
    row = CircleReference(0.2, x0=x0).at(0.0)
    assert row[:5].tolist() == list(x0)
    assert np.array_equal(np.signbit(row[:5]), np.signbit(np.asarray(x0)))


def test_rotation_solves_the_rolling_kinematics() -> None:
    """R_r' = hat(omega_r) R_r with omega_r = amp (cos ct, -sin ct, 0), by central differences."""
    amp, c, h = 0.7, 0.4, 1e-5
    R0 = chart_to_matrix(0.5, 0.3, -1.0)
    for t in (0.0 + 1e-3, 3.7, 250.0):
        dR = (circle_rotation(t + h, amp, c, R0) - circle_rotation(t - h, amp, c, R0)) / (2 * h)
        w = np.array([amp * math.cos(c * t), -amp * math.sin(c * t), 0.0])
        Rt = circle_rotation(t, amp, c, R0)
        np.testing.assert_allclose(dR, hat(w) @ Rt, atol=1e-8)
        np.testing.assert_allclose(Rt @ Rt.T, np.eye(3), atol=1e-12)


def test_no_horizon_ten_hours_in() -> None:
    ref = CircleReference(0.2)
    for t in (600.0, 3600.0, 36000.0):
        row = ref.at(t)
        assert np.all(np.isfinite(row))
        assert math.hypot(row[5], row[6]) == pytest.approx(0.2, rel=1e-12)


@pytest.mark.parametrize("name", ["ball_robot", "hil_demo"])
def test_the_robot_law_is_evaluated_against_the_closed_form(name) -> None:
    law = make_law(load_controller_config(SCENARIOS / f"{name}.toml"), 0.002)
    assert isinstance(law.reference, CircleReference)
    assert law.reference.t_end == math.inf
    assert np.all(np.isfinite(law.reference.at(1000.0)))
