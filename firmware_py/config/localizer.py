"""``[localizer]``: how the controller fuses absolute position fixes (docs/estimation.md,
"Position fixes").

The table's presence turns the fusion on; without it the estimator dead-reckons (the
fix filter is not built). The localizer itself (motion capture, UWB, a camera) is not
modelled here; the bench's stand-in is ``[localizer_sim]`` (``hil_bench.emulator.localizer``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from firmware_py.config.typed import require

__all__ = ["LocalizerParams"]


@dataclass(frozen=True)
class LocalizerParams:
    """Fusion of ``PositionFix`` frames into the shell EKF.

    gate_probability : chi-square quantile (2 dof) of the fix innovation gate.
    max_age_s : fixes older than this (capture to the current period) are ``late``; it is
        also the depth of the state history the filter re-runs from a fix's capture time.
    min_std_m : floor on the standard deviation a frame reports [m].
    alignment : ``"configured"`` (the localizer frame is ``origin``, ``heading`` in the
        controller's: ``z = origin + Rz(heading) p``) or ``"estimate"`` (the offset is
        fitted to the first ``align_fixes`` fixes against the dead reckoning, once they
        span ``align_min_span_m`` rms about their mean; fixes before are only collected).
    radius_state : estimate the rolling-radius scale as an extra state (initial standard
        deviation ``radius_scale_std``, random walk ``radius_scale_rw`` [1/sqrt(s)]).
    reacquire_after : consecutive gated fixes after which the position covariance is
        inflated by ``reacquire_std_m`` (a lost or never-acquired position); before the
        first accepted fix one gated fix suffices.
    degraded_after_s : no accepted fix for this long -> ``degraded`` (flag, log);
    fault_after_s : ... and for this long -> the latched fault ``localizer_stale``
        (None: never a fault).
    """

    gate_probability: float = 0.9999
    max_age_s: float = 0.25
    min_std_m: float = 0.001
    alignment: Literal["configured", "estimate"] = "configured"
    origin: tuple[float, float] = (0.0, 0.0)
    heading: float = 0.0
    align_fixes: int = 50
    align_min_span_m: float = 0.1
    radius_state: bool = False
    radius_scale_std: float = 0.05
    radius_scale_rw: float = 1.0e-4
    reacquire_after: int = 25
    reacquire_std_m: float = 1.0
    degraded_after_s: float = 0.5
    fault_after_s: float | None = None

    def __post_init__(self) -> None:
        require(0.5 < self.gate_probability < 1.0, "gate_probability",
                f"must be in (0.5, 1), got {self.gate_probability!r}")
        for name in ("max_age_s", "min_std_m", "align_min_span_m", "radius_scale_std",
                     "reacquire_std_m", "degraded_after_s"):
            value = getattr(self, name)
            require(math.isfinite(value) and value > 0.0, name, f"must be > 0, got {value!r}")
        require(self.radius_scale_rw >= 0.0, "radius_scale_rw",
                f"must be >= 0, got {self.radius_scale_rw!r}")
        require(self.align_fixes >= 3, "align_fixes", f"must be >= 3, got {self.align_fixes!r}")
        require(self.reacquire_after >= 1, "reacquire_after",
                f"must be >= 1, got {self.reacquire_after!r}")
        require(self.fault_after_s is None or self.fault_after_s >= self.degraded_after_s,
                "fault_after_s", f"must be >= degraded_after_s ({self.degraded_after_s}), "
                f"got {self.fault_after_s!r}")
