"""The values of the emulator's sensor frames, one compiled call per sample.

:func:`imu_values`: the shell's angular acceleration ``alpha`` from the plant
(:func:`hil_bench.plant.ball.ball_plant_accel`, rolling contact; zero while the robot is
held), the IMU reading of :func:`hil_bench.emulator.sensors._imu_kernel` from it, then the
gyro and accelerometer values clipped to the frames' ranges. :func:`encoder_values`: the
readings of :func:`hil_bench.emulator.sensors._encoder_kernel`, clipped to the encoder
frame's ranges. Why compiled: per sample the plant call, the sensor call, their array
arguments and the clipping cost more in Python than the arithmetic; these are the same
operations in the same order as the separate calls they replace
(:class:`hil_bench.emulator.imu_frames.ImuFrames` keeps them for a slipping contact).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hil_bench.emulator.sensors import _encoder_kernel, _imu_kernel
from hil_bench.plant.ball import ball_plant_accel

__all__ = ["imu_values", "encoder_values", "FRAME_LIMITS"]

#: The frames' ranges the readings are clipped to: gyro [rad/s], accel [m/s^2], encoder
#: angle [rad] and rate [rad/s].
FRAME_LIMITS = np.array([15.99, 156.8, 12.5, 60.0])


@njit(cache=True, error_model="numpy")
def _clip(x, limit):
    # as the frames' clip: NaN passes through (both tests false)
    if x > limit:
        return limit
    if x < -limit:
        return -limit
    return x


@njit(cache=True, error_model="numpy")
def imu_values(y, plant_t, tau, pv, ext, dist, released, geom, par, z, noise, has_mag,
               bias, lim, out):
    """IMU sample at plant state ``y`` (13,), plant time ``plant_t`` [s] and torques
    ``tau`` (2,) into ``out`` (9,): gyro clipped to ``+-lim[0]``, accel to ``+-lim[1]``, mag.

    ``geom`` (15,) the model's mount rotation, lever arm and field; ``par``, ``z``,
    ``noise``, ``has_mag`` as :func:`_imu_kernel`; ``bias`` (6,) gyro then accel bias,
    walked in place. Returns the saturation flag.
    """
    if released:
        alpha = ball_plant_accel(y, plant_t, tau, pv, ext, dist)[0:3]
    else:
        alpha = np.zeros(3)
    M = geom[0:9].reshape((3, 3))
    saturated = _imu_kernel(y[2:6], y[6:9], alpha, alpha, False, M, geom[9:12], geom[12:15],
                            par, z, noise, has_mag, bias[0:3], bias[3:6], out)
    for j in range(3):
        out[j] = _clip(out[j], lim[0])
        out[3 + j] = _clip(out[3 + j], lim[1])
    return saturated


@njit(cache=True, error_model="numpy")
def encoder_values(y, z, noisy, lsb, sigma, rate_range, lim, out):
    """Encoder readings at plant state ``y`` (13,) into ``out`` (4,): angles (2,) clipped to
    ``+-lim[2]``, rates (2,) to ``+-lim[3]``; the rest as :func:`_encoder_kernel`."""
    q = out[0:2]
    dq = out[2:4]
    _encoder_kernel(y[9:11], y[11:13], z, noisy, lsb, sigma, rate_range, q, dq)
    for j in range(2):
        out[j] = _clip(out[j], lim[2])
        out[2 + j] = _clip(out[2 + j], lim[3])
