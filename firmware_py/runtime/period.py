"""The compiled part of one control period of the ball robot: measured state, law, limits.

What :meth:`ControllerCore._control <firmware_py.runtime.core.ControllerCore._control>`
does one call after the other for the shell EKF and the ``ball_robot`` law, in one call:
the law's measured state from the filter (``estimation.measured``), its finiteness, the
law's step at ``t`` (``control.ball_robot_kernels.ball_robot_step``, eq. (41) of the
robot variant), and when the law reports no fault and a finite torque, the final clamp
and slew limit (``runtime.limits.limit_kernel``). Same operations in the same order as
the separate calls, so the same bits; the faults stay with the caller, which reads them
from the returned stage and ``diag``. Why one call: four dispatches and their argument
handling cost as much as the law's arithmetic.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from firmware_py.control.ball_robot_kernels import ball_robot_step
from firmware_py.estimation.measured import measured_state_kernel
from firmware_py.runtime.limits import limit_kernel

__all__ = ["STAGE_LAW", "STAGE_LIMITED", "STAGE_MEASURED", "ball_robot_period"]

#: what :func:`ball_robot_period` got to: the measured state is not finite (the law did
#: not run); the law ran, its output not limited (a fault code or a non-finite torque);
#: the law ran and ``tau_out`` holds the limited torque
STAGE_MEASURED, STAGE_LAW, STAGE_LIMITED = 0, 1, 2


@njit(cache=True)
def ball_robot_period(nominal: np.ndarray, q: np.ndarray, dq: np.ndarray, meas: np.ndarray,
                      t: float, z: np.ndarray, pv: np.ndarray, gv: np.ndarray, bkind: int,
                      border: int, nb: int, bparam: float, adaptive: bool, dt: float,
                      rkind: int, rp: np.ndarray, rtab: np.ndarray, tau_raw: np.ndarray,
                      z_new: np.ndarray, diag: np.ndarray, prev: np.ndarray, step: float,
                      lim: float, tau_out: np.ndarray) -> int:
    """``meas`` (12,) <- the measured state; if its sum (index order) is finite, the law's
    ``(tau_raw, z_new, diag)`` from ``z``; if then ``int(diag[0]) == 0`` and the sum of
    ``tau_raw`` is finite, ``tau_out`` <- the limited torque (``prev`` updated). Returns
    the ``STAGE_*`` reached."""
    measured_state_kernel(nominal, q, dq, meas)
    s = 0.0
    for i in range(meas.shape[0]):
        s += meas[i]
    if not math.isfinite(s):
        return STAGE_MEASURED
    ball_robot_step(t, meas, z, pv, gv, bkind, border, nb, bparam, adaptive, dt, rkind, rp,
                    rtab, tau_raw, z_new, diag)
    s = 0.0
    for i in range(tau_raw.shape[0]):
        s += tau_raw[i]
    d0 = diag[0]
    # int(d0) == 0 exactly when -1 < d0 < 1 (NaN fails both: the caller's int() decides)
    if d0 > -1.0 and d0 < 1.0 and math.isfinite(s):
        limit_kernel(tau_raw, prev, step, lim, tau_out)
        return STAGE_LIMITED
    return STAGE_LAW
