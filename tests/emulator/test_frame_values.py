"""The emulator's one-call sensor samples against the separate calls they replace."""

from __future__ import annotations

import numpy as np

from firmware_py.config.sensors import EncoderSpec, ImuSpec
from hil_bench.emulator.frame_values import encoder_values, imu_values
from hil_bench.emulator.sensors import EncoderModel, ImuModel, NormalBlocks
from hil_bench.plant.ball import BallPlant


def test_block_draws_are_the_per_sample_stream() -> None:
    blocks = NormalBlocks(np.random.default_rng(5), 3, block=4)
    rng = np.random.default_rng(5)
    for _ in range(10):                      # across two block refills
        assert np.array_equal(blocks.take(), rng.standard_normal(3))


def _plant() -> BallPlant:
    from hil_bench.hil.setup import scenario_with
    sc = scenario_with({})
    y0 = np.zeros(13)
    y0[2] = 1.0
    y0[6:9] = (0.4, -0.3, 0.2)
    y0[9:13] = (0.2, -0.1, 0.5, -0.7)
    return BallPlant(sc.plant.params, sc.plant.effects, y0=y0, t0=0.3)


def test_imu_values_equal_accel_then_measure_then_clip() -> None:
    plant = _plant()
    tau = np.array([0.8, -0.5])
    limits = np.array([15.99, 156.8, 12.5, 60.0])
    spec = ImuSpec(gyro_range=100.0, accel_range=400.0)
    a, b = (ImuModel(spec, R=plant.params.R, g=plant.params.g, seed=4) for _ in range(2))
    for k in range(3):
        y = plant.y.copy()
        y[6] = 10.0 * k                       # past the gyro frame's range at k = 2
        plant.y = y
        ref = np.empty(9)
        alpha = plant.accel(tau)[0:3]
        sat_ref = a.measure_into(y[2:6], y[6:9], alpha, ref)
        ref[0:3] = np.clip(ref[0:3], -limits[0], limits[0])
        ref[3:6] = np.clip(ref[3:6], -limits[1], limits[1])
        out = np.empty(9)
        sat = imu_values(y, plant.t, tau, plant.pv, plant.ext, plant.dist, True, b._geom,
                         b._par, b._z.take(), True, False, b._bias, limits, out)
        np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-12)
        assert sat == sat_ref
    assert out[0] == limits[0]
    np.testing.assert_allclose(b.gyro_bias, a.gyro_bias, rtol=1e-12)


def test_encoder_values_equal_measure_then_clip() -> None:
    plant = _plant()
    y = plant.y.copy()
    y[9], y[12] = 20.0, -80.0                 # past the frame's angle and rate ranges
    limits = np.array([15.99, 156.8, 12.5, 60.0])
    spec = _enc_spec()
    a, b = EncoderModel(spec, seed=2), EncoderModel(spec, seed=2)
    q, dq = a.measure(y[9:11], y[11:13])
    out = np.empty(4)
    encoder_values(y, b._z.take(), True, spec.angle_lsb, spec.rate_noise_std,
                   spec.rate_range, limits, out)
    ref = np.concatenate([np.clip(q, -12.5, 12.5), np.clip(dq, -60.0, 60.0)])
    np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-12)
    assert out[0] == 12.5 and out[3] == -60.0


def _enc_spec() -> EncoderSpec:
    return EncoderSpec(rate_range=100.0)
