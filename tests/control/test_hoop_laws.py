"""Hoop laws: eq. (17) makes e_w' = R e - k_w e_w - tau_a exactly on the model; the robot
variant's modified Step 1 keeps that and its linearised closed loop is stable."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from firmware_py.control import registry
from firmware_py.control.basis import BasisConfig, basis_values
from firmware_py.control.hoop_paper import Gains as PaperGains
from firmware_py.control.hoop_paper import HoopPaperLaw
from firmware_py.control.hoop_robot import Gains as RobotGains
from firmware_py.control.hoop_robot import HoopRobotLaw
from firmware_py.control.interface import FAULT_SINGULAR_GAIN
from firmware_py.control.reference import QuinticRestToRest
from firmware_py.control.registry import load_controller_config
from firmware_py.model.hoop import hoop_accelerations, hoop_param_vector
from firmware_py.model.params import HoopParams

SCEN = Path(__file__).parents[2] / "hil_bench" / "scenarios"
P = HoopParams(m=0.5, mp=1.0, R=0.2, l=0.15, g=9.8, Jp_extra=0.03)
PV = hoop_param_vector(P)
REF = QuinticRestToRest(0.0, 1.0, 5.0)
RNG = np.random.default_rng(3)


def _random_meas() -> np.ndarray:
    return np.array([RNG.uniform(-0.5, 1.5), RNG.uniform(-5, 5), RNG.uniform(-1.2, 1.2),
                     RNG.uniform(-5, 5), RNG.uniform(-5, 5)])


def _wd(law, t: float, meas: np.ndarray, z: np.ndarray) -> float:
    return float(law.desired_velocity(t, meas, z)[0])


def _ew_rate(law, t: float, meas: np.ndarray, z: np.ndarray, tau: float, h: float = 1e-6):
    """e_w' = w_d' - phi'' along the model's motion under tau (central difference of w_d)."""
    ddphi, ddth = hoop_accelerations(meas[2], meas[4], tau, 0.0, 0.0, PV)
    dmeas = np.array([-P.R * meas[3], meas[3], meas[4], ddphi, ddth])
    wd_p = _wd(law, t + h, meas + h * dmeas, z)
    wd_m = _wd(law, t - h, meas - h * dmeas, z)
    return (wd_p - wd_m) / (2 * h) - ddphi


@pytest.mark.parametrize("t", [0.7, 2.5, 4.1])
def test_paper_law_gives_the_designed_error_dynamics(t: float) -> None:
    law = HoopPaperLaw(PV, PaperGains(18.0, 35.0), REF, 0.002, adaptive=False)
    z = law.reset()
    for _ in range(5):
        meas = _random_meas()
        tau, _, diag = law.rate(t, meas, z)
        e, e_w = diag[2], diag[3]
        expected = P.R * e - 35.0 * e_w
        np.testing.assert_allclose(_ew_rate(law, t, meas, z, tau[0]), expected, rtol=1e-6,
                                   atol=1e-6)


def test_paper_law_adaptive_term_and_update() -> None:
    law = HoopPaperLaw(PV, PaperGains(18.0, 35.0), REF, 0.002, adaptive=True)
    z = np.array([0.3, -0.2, 0.05])
    meas = _random_meas()
    t = 1.5
    tau, zdot, diag = law.rate(t, meas, z)
    np.testing.assert_allclose(zdot, diag[3] * np.array([1.0, t, t * t]))  # eq. (16)
    tau0, _, _ = HoopPaperLaw(PV, PaperGains(18.0, 35.0), REF, 0.002, adaptive=False).rate(
        t, meas, np.zeros(3))
    np.testing.assert_allclose(tau[0] - tau0[0], diag[6], rtol=1e-9)


def test_point_mass_gain_vanishes_and_the_guard_reports() -> None:
    pm = hoop_param_vector(HoopParams(m=0.5, mp=1.0, R=0.2, l=0.15, g=9.8))
    law = HoopPaperLaw(pm, PaperGains(), REF, 0.002, sigma_guard=1e-3)
    th = np.arccos(0.15 / 0.2)  # cos(theta) = l / R: Hop = 0
    tau, znew, diag = law.step(1.0, np.array([0.0, 0.0, th, 0.0, 0.0]), law.reset())
    assert diag[0] == FAULT_SINGULAR_GAIN and tau[0] == 0.0 and diag[1] < 1e-3


@pytest.mark.parametrize("t", [0.7, 3.3, 12.0])
def test_robot_law_keeps_the_designed_error_dynamics(t: float) -> None:
    gains = RobotGains(k=18.0, kw=35.0, c_th=1.0, c_dth=-0.2, fat_step1=True)
    law = HoopRobotLaw(PV, gains, REF, 0.002, adaptive=True, basis_code=2, basis_order=2,
                       basis_param=0.63, gamma=0.0)  # gamma 0: ahat' = 0, so w_d' is exact
    z = np.concatenate([RNG.normal(size=5) * 0.1, RNG.normal(size=5) * 0.1, [0.0]])
    phi, _ = basis_values(BasisConfig("fourier", 2, window_s=0.63), np.array([t]))
    dhat_phi = float(z[:5] @ phi[0])
    for _ in range(5):
        meas = _random_meas()
        tau, _, diag = law.step(t, meas, z)
        expected = P.R * diag[2] - 35.0 * diag[3] - dhat_phi
        np.testing.assert_allclose(_ew_rate(law, t, meas, z, tau[0]), expected, rtol=1e-6,
                                   atol=1e-6)


def _linear_poles(c1: float, c2: float, k: float, p: HoopParams) -> np.ndarray:
    """Poles of (e, theta, theta') with phi' = w_d held, linearised at rest (docs/control.md)."""
    a = p.mp * p.R * p.l
    J1, J2, b = p.Jc - a, p.Jp - a, p.mp * p.g * p.l
    D = J2 + c2 * J1
    A = np.array([[-k, p.R * c1, p.R * c2], [0.0, 0.0, 1.0],
                  [-(J1 * k * k / p.R) / D, (-b + J1 * k * c1) / D,
                   (-J1 * c1 + J1 * k * c2) / D]])
    return np.linalg.eigvals(A)


def test_robot_damping_makes_the_zero_dynamics_stable_for_model_and_plant() -> None:
    cfg = load_controller_config(SCEN / "hoop_robot.toml")
    g = cfg.law.gains
    true = HoopParams(m=0.55, mp=1.2, R=0.22, l=0.16, g=9.85, Jp_extra=0.03)
    for p in (cfg.model, true):
        assert np.max(_linear_poles(0.0, 0.0, g.k, p).real) > -1e-9   # paper: undamped
        assert np.max(_linear_poles(g.c_th, g.c_dth, g.k, p).real) < -0.3


def test_registry_builds_both_hoop_laws() -> None:
    cfg = load_controller_config(SCEN / "hoop_robot.toml")
    law = registry.make_law(cfg, 0.002)
    assert isinstance(law, HoopRobotLaw) and law.n_state == 2 * 5 + 1
    paper = dataclasses.replace(cfg, law=dataclasses.replace(cfg.law, kind="hoop_paper",
                                                             gains=PaperGains()))
    assert isinstance(registry.make_law(paper, 0.002), HoopPaperLaw)
