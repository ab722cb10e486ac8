"""What :class:`~firmware_py.runtime.core.ControllerCore` is built from: the estimator of
``[runtime] estimator`` and a warm-up of the law's and the estimator's kernels.

Construction only: nothing here runs in a control period.
"""

from __future__ import annotations

import numpy as np

from firmware_py.config.controller import ControllerConfig
from firmware_py.config.runtime import RuntimeConfig
from firmware_py.config.sensors import EncoderSpec, EstimatorParams, ImuSpec
from firmware_py.config.typed import ConfigError
from firmware_py.control.interface import Law, period_step
from firmware_py.estimation import ShellEstimator
from firmware_py.estimation.fix import PositionFixFilter
from firmware_py.model.kinematics import contact_to_quat
from firmware_py.runtime.limits import TorqueLimiter
from firmware_py.runtime.passthrough import PassThroughEstimator

__all__ = ["make_estimator", "shell_estimator", "warm_up"]


def shell_estimator(config: ControllerConfig, dt: float,
                    quat0: np.ndarray | tuple[float, ...] = (1.0, 0.0, 0.0, 0.0),
                    pos0: np.ndarray | tuple[float, ...] = (0.0, 0.0)) -> ShellEstimator:
    """The shell EKF of ``config`` (``[imu]``, ``[encoders]``, ``[model]``, ``[estimator]``,
    defaults for absent tables) for period ``dt``, at ``quat0`` and ``pos0``."""
    return ShellEstimator(getattr(config, "imu", None) or ImuSpec(),
                          getattr(config, "encoders", None) or EncoderSpec(), config.model,
                          estimator=getattr(config, "estimator", None) or EstimatorParams(),
                          dt=dt, quat0=tuple(quat0), position0=tuple(pos0))


def make_estimator(config: ControllerConfig, rt: RuntimeConfig, dt: float, quat0: np.ndarray,
                   pos0: np.ndarray) -> ShellEstimator | PositionFixFilter | PassThroughEstimator:
    """The estimator of ``rt.estimator``, started at orientation ``quat0`` and contact
    point ``pos0``: the shell EKF (fusing position fixes when ``[localizer]`` is set), or
    the pass-through stand-in (no filtering; it dead-reckons with the same calibrated
    rolling radius)."""
    localizer = getattr(config, "localizer", None)
    if rt.estimator == "passthrough":
        if localizer is not None:
            raise ConfigError("localizer: position fixes need [runtime] estimator = 'ekf'")
        imu = getattr(config, "imu", None)
        mount = imu.mount_quat if imu is not None else (1.0, 0.0, 0.0, 0.0)
        est = getattr(config, "estimator", None) or EstimatorParams()
        return PassThroughEstimator(config.model.R * est.rolling_radius_scale, mount, quat0,
                                    pos0)
    shell = shell_estimator(config, dt, quat0, pos0)
    return shell if localizer is None else PositionFixFilter(shell, localizer)


def warm_up(law: Law, config: ControllerConfig, rt: RuntimeConfig, dt: float,
            x0: np.ndarray) -> None:
    """Call the law and a scratch estimator once, at the reference's start ``x0`` (5,).

    The first call of a numba kernel compiles it; done here, that cost stays out of the
    first real-time period. The scratch copies leave the core's own law state and
    estimator untouched.
    """
    meas = np.zeros(12)
    meas[0:5] = x0
    law.step(0.0, meas, law.reset())
    scratch = make_estimator(config, rt, dt, contact_to_quat(x0), x0[:2])
    scratch.predict(dt)
    scratch.update_imu(np.zeros(3), np.array([0.0, 0.0, 9.81]), 0.0)
    # a second sample: the pass-through estimator integrates from the previous one
    scratch.update_imu(np.zeros(3), np.array([0.0, 0.0, 9.81]), dt)
    scratch.update_encoders(np.zeros(2), np.zeros(2), 0.0)
    if type(scratch) is ShellEstimator:     # the core's per-period call (period_kernel)
        scratch.predict_update_imu(dt, np.zeros(3), np.array([0.0, 0.0, 9.81]), 2.0 * dt)
    if isinstance(scratch, PositionFixFilter):     # the fix fusion's, replay included
        scratch.exercise_kernels()
    if isinstance(scratch, (ShellEstimator, PositionFixFilter)):
        scratch.reacquire_gyro(np.zeros(3))        # first called in a slip transient
    scratch.estimate()
    scratch.measured_state(np.zeros(12))
    TorqueLimiter(1.0, 1.0, 2).apply(np.zeros(2), dt)   # the limiter's kernel
    # the law's period step with this estimator (its own compiled one, when it builds
    # one), on scratch objects; a fault it finds on them is of no interest here
    faults: list[str] = []
    period_step(law, scratch, TorqueLimiter(1.0, 0.0, law.n_tau), dt, meas,
                faults.append).run(0.0)
