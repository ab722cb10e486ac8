"""The shell IMU's frames: gyro and accelerometer every sample, the magnetometer every
tenth, from the plant's state and acceleration through the IMU model
(:class:`hil_bench.emulator.sensors.ImuModel`: noise, bias, quantisation), clipped to the
frames' ranges (saturation is flagged in the status bits).

A rolling plant takes one compiled call per sample
(:func:`hil_bench.emulator.frame_values.imu_values`, compiled at construction so the
first sample does not stall a real-time loop); a slipping one the plant's centre
acceleration and the model's own call (a slipping shell's centre does not accelerate as
``alpha x r``, ``hil_bench.plant.slip``).
"""

from __future__ import annotations

from collections.abc import Callable

import can
import numpy as np

import can_protocol as cp
from firmware_py.config.sensors import ImuSpec
from hil_bench.emulator.frame_values import FRAME_LIMITS, imu_values
from hil_bench.emulator.sensors import ImuModel
from hil_bench.plant.ball import BallPlant

__all__ = ["ImuFrames"]

Emit = Callable[[list[can.Message], str, can.Message, float], None]


def _clip(x: float, limit: float) -> float:
    return limit if x > limit else -limit if x < -limit else x


class ImuFrames:
    """The IMU of ``spec`` on the shell of radius ``R`` under gravity ``g``; its frames
    are sent with ``tx`` through ``emit`` (the fault injector's stream ``imu``)."""

    def __init__(self, spec: ImuSpec, *, R: float, g: float, seed: int, noise: bool,
                 tx: cp.Sender, emit: Emit, scratch: BallPlant) -> None:
        self.imu = ImuModel(spec, R=R, g=g, seed=seed, noise=noise)
        self.period = 1.0 / spec.rate_hz
        self.has_mag = bool(spec.magnetometer)
        self.tx = tx
        self.emit = emit
        #: samples sent (the magnetometer goes with every tenth, from the first)
        self.n = 0
        self._reading = np.empty(9)
        self._zero3 = np.zeros(3)
        imu = self.imu
        imu_values(scratch.y, 0.0, np.zeros(2), scratch.pv, scratch.ext, scratch.dist, True,
                   imu.geom, imu.par, imu.no_draws, False, imu.has_mag, np.zeros(6),
                   FRAME_LIMITS, np.empty(9))

    def frames(self, t: float, plant: BallPlant, tau: np.ndarray, released: bool,
               faults_on: bool, out: list[can.Message]) -> None:
        """The sample at ``t`` of ``plant`` under joint torques ``tau`` into ``out``
        (through the fault injector when ``faults_on``)."""
        self.n += 1
        if plant.slips:
            self._frames_slipping(t, plant, tau, released, faults_on, out)
            return
        imu = self.imu
        reading = self._reading
        # plant acceleration, sensor model and the frames' clip in one compiled call
        saturated = imu_values(plant.y, plant.t, tau, plant.pv, plant.ext, plant.dist,
                               released, imu.geom, imu.par, imu.draws(), imu.noise,
                               imu.has_mag, imu.bias, FRAME_LIMITS, reading)
        self._out(t, out, reading.tolist(), 1 if saturated else 0, faults_on)

    def _frames_slipping(self, t: float, plant: BallPlant, tau: np.ndarray, released: bool,
                         faults_on: bool, out: list[can.Message]) -> None:
        y = plant.y
        alpha = plant.accel(tau)[0:3] if released else self._zero3
        ca = plant.centre_accel(tau) if released else None
        reading = self._reading
        saturated = self.imu.measure_into(y[2:6], y[6:9], alpha, reading, ca)
        r = reading.tolist()
        g, a = FRAME_LIMITS[0], FRAME_LIMITS[1]
        r[0:6] = [_clip(r[0], g), _clip(r[1], g), _clip(r[2], g),
                  _clip(r[3], a), _clip(r[4], a), _clip(r[5], a)]
        self._out(t, out, r, 1 if saturated else 0, faults_on)

    def _out(self, t: float, out: list[can.Message], r: list[float], status: int,
             faults_on: bool) -> None:
        # r: gyro and accel already clipped to the frames' ranges, mag
        tx = self.tx
        gyro = tx.imu_gyro(r[0], r[1], r[2], status, t)
        accel = tx.imu_accel(r[3], r[4], r[5], status, t)
        mag = (tx.imu_mag(r[6], r[7], r[8], timestamp=t)
               if self.has_mag and (self.n - 1) % 10 == 0 else None)
        if faults_on:
            emit = self.emit
            emit(out, "imu", gyro, t)
            emit(out, "imu", accel, t)
            if mag is not None:
                emit(out, "imu", mag, t)
        else:
            out.append(gyro)
            out.append(accel)
            if mag is not None:
                out.append(mag)
