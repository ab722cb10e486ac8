"""The law interface: measured-state layouts, fault codes, the ``Law`` protocol and the
period step through which the controller runs a law.

A law keeps its configuration immutable and ALL mutable state in one flat float array ``z``,
so ``step`` is a pure function ``(t, meas, z) -> (tau, z_new, diag)``. See docs/api-control.md.

The controller runs a law one control period at a time through a :class:`PeriodStep`: the
measured state from the estimator, the law's step, the final torque limits, the faults by
reason. A law may build its own (``law.period_step(...)``, e.g. one compiled call for the
whole period); :func:`period_step` falls back to :class:`SampledPeriod`, the same steps
one call after the other, for any law that does not or cannot with that estimator.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

__all__ = [
    "HOOP_S", "HOOP_PHI", "HOOP_THETA", "HOOP_DPHI", "HOOP_DTHETA", "HOOP_NMEAS",
    "BALL_X", "BALL_OMEGA", "BALL_Q", "BALL_DQ", "BALL_NMEAS",
    "FAULT_NONE", "FAULT_SINGULAR_GAIN", "FAULT_NONFINITE", "FAULT_CHART", "FAULT_ADAPT_BOUND",
    "FAULT_REASONS", "fault_reason", "step_fault", "Law", "Reference", "PeriodStep",
    "SampledPeriod", "period_step",
]

# hoop measured state (5,): s [m], phi [rad], theta [rad], dphi [rad/s], dtheta [rad/s]
HOOP_S, HOOP_PHI, HOOP_THETA, HOOP_DPHI, HOOP_DTHETA = 0, 1, 2, 3, 4
HOOP_NMEAS = 5

# ball measured state (12,): x = (u_b, v_b, u_o, v_o, psi), omega (world), q, dq
BALL_X = slice(0, 5)
BALL_OMEGA = slice(5, 8)
BALL_Q = slice(8, 10)
BALL_DQ = slice(10, 12)
BALL_NMEAS = 12

FAULT_NONE = 0
FAULT_SINGULAR_GAIN = 1
FAULT_NONFINITE = 2
FAULT_CHART = 3
FAULT_ADAPT_BOUND = 4

FAULT_REASONS: dict[int, str] = {
    FAULT_SINGULAR_GAIN: "control gain singular (sigma_min below guard)",
    FAULT_NONFINITE: "non-finite value in the law",
    FAULT_CHART: "contact chart singular (|v_o| near pi/2)",
    FAULT_ADAPT_BOUND: "adaptive parameter left its bound",
}


def fault_reason(code: float) -> str | None:
    """Text for the fault code in ``diag[0]`` (``None`` when there is no fault)."""
    c = int(code)
    if c == FAULT_NONE:
        return None
    return FAULT_REASONS.get(c, f"fault code {c}")


def step_fault(tau_raw: np.ndarray, diag: np.ndarray) -> str | None:
    """The controller's fault reason for one law step, or None: the law's fault code
    (``diag[0]``) first, then a non-finite torque (docs/runtime.md, the fault table)."""
    code = int(diag[0])
    if code in (FAULT_SINGULAR_GAIN, FAULT_CHART):
        return f"singularity:{fault_reason(code)}"
    # a plain sum adds in the order np.sum does below 8 elements, at a fraction of the cost
    if code == FAULT_NONFINITE or not math.isfinite(sum(np.asarray(tau_raw).tolist())):
        return "law_nonfinite"
    if code != 0:
        return f"law_fault:{fault_reason(code)}"
    return None


class Reference(Protocol):
    """A reference trajectory; ``at(t)`` gives the row the law needs (docs/api-control.md)."""

    n_ref: int

    def at(self, t: float) -> np.ndarray: ...

    def sample(self, times: np.ndarray) -> np.ndarray: ...


class Law(Protocol):
    """A control law over (time, measured state, law state).

    Optionally also ``period_step(estimator, limiter, dt, meas, fault, advance)``: its own
    :class:`PeriodStep` with that estimator, or None (:func:`period_step`).
    """

    system: str
    dt: float
    n_state: int
    n_tau: int
    adaptive: bool
    diag_names: tuple[str, ...]
    adapt_slices: dict[str, slice]
    reference: Reference

    def reset(self) -> np.ndarray: ...

    def step(
        self, t: float, meas: np.ndarray, z: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...

    def rate(
        self, t: float, meas: np.ndarray, z: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...


class PeriodStep(Protocol):
    """One control period of a law, from the estimator's state to the limited torque.

    ``run(t)`` at law time ``t`` [s] writes the measured state into the buffer it was built
    with and returns the limited torque (n_tau,), or None after calling its ``fault``
    callback with the reason (the period then sends zero torque). ``z`` is the law's state
    (kept only when the step succeeds), ``diag`` the last step's diagnostics; ``reset()``
    starts the law again from ``law.reset()``.
    """

    z: np.ndarray
    diag: np.ndarray

    def reset(self) -> None: ...

    def run(self, t: float) -> np.ndarray | None: ...


class SampledPeriod:
    """:class:`PeriodStep` of any law: ``estimator.measured_state``, its finiteness, the
    optional ``advance(t)`` (live setpoints), ``law.step``, :func:`step_fault`, then
    ``limiter.apply``.

    Parameters
    ----------
    law : the law (``reset``, ``step``, ``diag_names``).
    estimator : anything with ``measured_state(out) -> reason | None``.
    limiter : the final clamp (``apply(tau, dt)``).
    dt : control period [s].
    meas : (12,) buffer the measured state is written into.
    fault : ``fault(reason)``, called on a fault (the step returns None).
    advance : called with ``t`` before the law's step, or None.
    """

    def __init__(self, law: Any, estimator: Any, limiter: Any, dt: float, meas: np.ndarray,
                 fault: Callable[[str], None],
                 advance: Callable[[float], None] | None = None) -> None:
        self.law, self.estimator, self.limiter = law, estimator, limiter
        self.dt, self.meas, self.fault, self.advance = dt, meas, fault, advance
        self.z: np.ndarray = law.reset()
        self.diag: np.ndarray = np.zeros(len(law.diag_names))

    def reset(self) -> None:
        """Start the law again from its fresh state."""
        self.z = self.law.reset()

    def run(self, t: float) -> np.ndarray | None:
        """One period at law time ``t`` [s] (:class:`PeriodStep`)."""
        meas = self.meas
        # the estimator looked up on each call: its methods may be replaced (tests)
        reason = self.estimator.measured_state(meas)
        if reason is not None:
            self.fault(reason)
            return None
        # NaN and inf propagate into the sum (a plain sum: numpy's costs microseconds)
        if not math.isfinite(sum(meas.tolist())):
            self.fault("estimator_nonfinite")
            return None
        if self.advance is not None:
            self.advance(t)
        tau_raw, z_new, diag = self.law.step(t, meas, self.z)
        self.diag = diag
        reason = step_fault(tau_raw, diag)
        if reason is not None:
            self.fault(reason)
            return None
        self.z = z_new
        return self.limiter.apply(tau_raw, self.dt)


def period_step(law: Any, estimator: Any, limiter: Any, dt: float, meas: np.ndarray,
                fault: Callable[[str], None],
                advance: Callable[[float], None] | None = None) -> PeriodStep:
    """The period step of ``law`` with ``estimator``: the law's own when it builds one
    (``law.period_step(estimator, limiter, dt, meas, fault, advance)`` not None), else a
    :class:`SampledPeriod` (arguments as there)."""
    own = getattr(law, "period_step", None)
    step = own(estimator, limiter, dt, meas, fault, advance) if own is not None else None
    return step if step is not None else SampledPeriod(law, estimator, limiter, dt, meas,
                                                       fault, advance)
