"""Friction-limited rolling (hil_bench.plant.slip): stick equals the rolling plant, slip
dissipates energy, creep moves only the position."""

from __future__ import annotations

import numpy as np
import pytest

from firmware_py.config.typed import ConfigError
from firmware_py.model.params import BallParams
from hil_bench.plant.ball import BallPlant, ball_plant_energy, ball_plant_params
from hil_bench.plant.effects import PlantEffects
from hil_bench.plant.slip import slip_energy

BALL = BallParams(m=0.5, mp=1.0, R=0.2, l=0.15, Jpc=0.02)
EFFECTS = dict(external_torque=(-0.05, 0.07, 0.0), rolling_viscous=0.005, rolling_coulomb=0.02,
               coulomb_speed=0.05, dist_axis=(0, 1), dist_amp=(0.5, 0.5), dist_freq=(4.4, 8.2),
               dist_phase=(0.0, 1.0))


def _start(q1: float = 0.4) -> np.ndarray:
    y = np.zeros(13)
    y[2] = 1.0
    y[6:9] = [0.5, -1.0, 0.3]
    y[9:13] = [q1, -0.3, 1.0, 2.0]
    return y


POINT = BallParams(m=0.5, mp=1.0, R=0.2, l=0.15, Jpc=0.0)   # no constraint-torque work


def _run(effects: PlantEffects, y0: np.ndarray, T: float = 2.0, torque: bool = True,
         params: BallParams = BALL):
    plant = BallPlant(params, effects, y0=y0)
    rng = np.random.default_rng(4)
    states, slips = [plant.y.copy()], [0.0]
    for k in range(int(T / 0.002)):
        tau = rng.uniform(-0.5, 0.5, 2) if torque else np.zeros(2)
        plant.advance((k + 1) * 0.002, tau, dt=5e-4)
        states.append(plant.y.copy())
        slips.append(float(np.hypot(*plant.slip_velocity)))
    return np.array(states), np.array(slips), plant


def test_large_mu_equals_the_rolling_plant() -> None:
    ref, _, _ = _run(PlantEffects(**EFFECTS), _start())
    big, slips, _ = _run(PlantEffects(**EFFECTS, friction_mu=1e6), _start())
    assert slips.max() == 0.0
    assert np.abs(big - ref).max() <= 1e-12


def test_small_mu_slips_and_energy_is_dissipated_never_created() -> None:
    y0 = _start(q1=1.2)
    pv = ball_plant_params(POINT)
    free, _, _ = _run(PlantEffects(), y0, torque=False, params=POINT)
    e_free = np.array([ball_plant_energy(y, pv) for y in free])
    assert np.ptp(e_free) < 1e-8                      # rolling without losses conserves
    plant = BallPlant(POINT, PlantEffects(friction_mu=0.05), y0=y0)
    energies, slips = [], []
    for k in range(1000):
        plant.advance((k + 1) * 0.002, np.zeros(2), dt=5e-4)
        ys = np.concatenate([plant.y, plant.slip_velocity])
        energies.append(slip_energy(ys, pv))
        slips.append(np.hypot(*plant.slip_velocity))
    energies = np.array(energies)
    assert max(slips) > 0.01                          # it slipped
    assert np.all(np.diff(energies) <= 1e-9)          # never created
    assert energies[-1] < slip_energy(np.concatenate([y0, [0.0, 0.0]]), pv) - 1e-3


def test_a_torque_pulse_slips_then_the_shell_rolls_again() -> None:
    plant = BallPlant(POINT, PlantEffects(friction_mu=0.3, rolling_viscous=0.02),
                      y0=_start(q1=0.0) * 0 + np.eye(13)[2])
    slips = []
    for k in range(500):
        tau = np.array([1.0, 0.0]) if k < 50 else np.zeros(2)
        plant.advance((k + 1) * 0.002, tau, dt=5e-4)
        slips.append(np.hypot(*plant.slip_velocity))
    slips = np.array(slips)
    assert slips[:50].max() > 0.05              # the pulse needs more than mu N
    assert np.all(slips[100:] == 0.0)           # and then it rolls again


def test_slip_moves_the_robot_differently_from_rolling() -> None:
    ref, _, _ = _run(PlantEffects(), _start(q1=1.2), torque=False)
    slid, slips, _ = _run(PlantEffects(friction_mu=0.05), _start(q1=1.2), torque=False)
    assert slips.max() > 0.01
    assert np.hypot(*(slid[-1, 0:2] - ref[-1, 0:2])) > 1e-3


def test_creep_moves_the_position_only() -> None:
    ref, _, _ = _run(PlantEffects(**EFFECTS, friction_mu=1e6), _start())
    crept, _, _ = _run(PlantEffects(**EFFECTS, friction_mu=1e6, creep=1e-3), _start())
    assert np.abs(crept[:, 2:] - ref[:, 2:]).max() == 0.0
    drift = np.hypot(*(crept[-1, 0:2] - ref[-1, 0:2]))
    assert 1e-6 < drift < 0.01


def test_slip_config_validation() -> None:
    with pytest.raises(ConfigError, match="friction_mu"):
        PlantEffects(friction_mu=0.0)
    with pytest.raises(ConfigError, match="creep"):
        PlantEffects(creep=1e-3)
