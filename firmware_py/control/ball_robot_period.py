"""The ball robot law's own control period with the shell EKF: measured state, law, limits
in one compiled call (:class:`BallRobotPeriod`, the law's ``period_step``).

What :class:`~firmware_py.control.interface.SampledPeriod` does one call after the other,
in one call: the law's measured state from the filter (``estimation.measured``), its
finiteness, the law's step at ``t`` (``control.ball_robot_kernels.ball_robot_step``,
eq. (41) of the robot variant), and when the law reports no fault and a finite torque,
the controller's final clamp and slew limit (``runtime.limits.limit_kernel``). Same
operations in the same order as the separate calls, so the same bits; the faults are
read from the returned stage and ``diag`` as there. Why one call: four dispatches and
their argument handling cost as much as the law's arithmetic.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numba import njit

from firmware_py.control.ball_robot_kernels import ball_robot_step
from firmware_py.control.interface import step_fault
from firmware_py.estimation.estimator import ShellEstimator
from firmware_py.estimation.measured import measured_state_kernel
from firmware_py.runtime.limits import TorqueLimiter, limit_kernel

__all__ = ["STAGE_LAW", "STAGE_LIMITED", "STAGE_MEASURED", "BallRobotPeriod",
           "ball_robot_period"]

#: what :func:`ball_robot_period` got to: the measured state is not finite (the law did
#: not run); the law ran, its output not limited (a fault code or a non-finite torque);
#: the law ran and ``tau_out`` holds the limited torque
STAGE_MEASURED, STAGE_LAW, STAGE_LIMITED = 0, 1, 2


@njit(cache=True)
def ball_robot_period(nominal: np.ndarray, q: np.ndarray, dq: np.ndarray, meas: np.ndarray,
                      t: float, z: np.ndarray, pv: np.ndarray, gv: np.ndarray, bkind: int,
                      border: int, nb: int, bparam: float, adaptive: bool, dt: float,
                      fe: bool, fp: np.ndarray, fsig: int, rkind: int, rp: np.ndarray,
                      rtab: np.ndarray, tau_raw: np.ndarray,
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
    ball_robot_step(t, meas, z, pv, gv, bkind, border, nb, bparam, adaptive, dt, fe, fp, fsig,
                    rkind, rp, rtab, tau_raw, z_new, diag)
    s = 0.0
    for i in range(tau_raw.shape[0]):
        s += tau_raw[i]
    d0 = diag[0]
    # int(d0) == 0 exactly when -1 < d0 < 1 (NaN fails both: the caller's int() decides)
    if d0 > -1.0 and d0 < 1.0 and math.isfinite(s):
        limit_kernel(tau_raw, prev, step, lim, tau_out)
        return STAGE_LIMITED
    return STAGE_LAW


class BallRobotPeriod:
    """:class:`~firmware_py.control.interface.PeriodStep` of a ``ball_robot`` law with the
    shell EKF (``ShellEstimator``: ``fault_reason``, ``ekf.nominal``, ``q``, ``dq``), in one
    call of :func:`ball_robot_period`; the faults as the sampled period's."""

    def __init__(self, law: Any, estimator: Any, limiter: TorqueLimiter, dt: float,
                 meas: np.ndarray, fault: Callable[[str], None]) -> None:
        self.law, self.estimator, self.limiter = law, estimator, limiter
        self.dt, self.meas, self.fault = dt, meas, fault
        # the law's constant data, gathered once
        self._args = (law.pv, law.gv, law.bkind, law.border, law.nb_fixed, law.bparam,
                      law.adaptive, law.dt, law.fe, law.fp, law.fsig, law.rkind, law.rp,
                      law.rtab)
        self._n_state = law.n_state
        self._n_diag = len(law.diag_names)
        self._tau_raw = np.empty(2)          # scratch: read only by the fault check
        self.z: np.ndarray = law.reset()
        self.diag: np.ndarray = np.zeros(self._n_diag)

    @staticmethod
    def fits(estimator: Any) -> bool:
        """Whether this period can run with ``estimator`` (the shell EKF itself: its
        measured state is the compiled kernel's)."""
        return type(estimator) is ShellEstimator

    def reset(self) -> None:
        """Start the law again from its fresh state."""
        self.z = self.law.reset()

    def run(self, t: float) -> np.ndarray | None:
        """One period at law time ``t`` [s] (``PeriodStep``)."""
        est = self.estimator
        reason = est.fault_reason
        if reason is not None:
            self.fault(reason)
            return None
        tau_raw = self._tau_raw
        z_new = np.empty(self._n_state)
        diag = np.empty(self._n_diag)
        tau = np.empty(2)
        lim = self.limiter
        stage = ball_robot_period(est.ekf.nominal, est.q, est.dq, self.meas, t, self.z,
                                  *self._args, tau_raw, z_new, diag, lim.prev,
                                  lim.slew * self.dt, lim.tau_max, tau)
        if stage == STAGE_MEASURED:
            self.fault("estimator_nonfinite")
            return None
        self.diag = diag
        if stage != STAGE_LIMITED:
            reason = step_fault(tau_raw, diag)
            if reason is not None:
                self.fault(reason)
                return None
        self.z = z_new
        return tau
