"""``[law]`` and its sub-tables: the law's kind, basis, limits, adaptation and learnt frequency.

Plain typed tables (:func:`firmware_py.config.typed.build`). ``[law.gains]`` depends on the
law: it stays the file's mapping here and the law registry types it
(:func:`firmware_py.control.registry.check_law`), so that reading a configuration loads no
law and no compiled kernel.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Literal

from firmware_py.config.typed import require

__all__ = ["BASIS_CODES", "DEFAULT_WINDOW_S", "BasisConfig", "FrequencyConfig", "LimitsConfig",
           "AdaptationConfig", "LawConfig"]

BASIS_CODES: dict[str, int] = {"polynomial": 0, "chebyshev": 1, "fourier": 2}
DEFAULT_WINDOW_S = 10.0


@dataclass(frozen=True)
class BasisConfig:
    """``[law.basis]``: kind, order N, and the time parameter of the family.

    window_s : chebyshev half-period / fourier period [s] (``None``: what the law derives
    from its reference, :meth:`with_window`; 10 s for laws that do not); time_clip_s :
    polynomial clip [s] (``None`` = the paper's unbounded t^i).
    """

    kind: Literal["polynomial", "chebyshev", "fourier"] = "polynomial"
    order: int = 2
    window_s: float | None = None
    time_clip_s: float | None = None

    def __post_init__(self) -> None:
        require(0 <= self.order <= 12, "order", f"must be in 0..12, got {self.order!r}")
        require(self.window_s is None or self.window_s > 0.0, "window_s",
                f"must be > 0, got {self.window_s!r}")
        require(self.time_clip_s is None or self.time_clip_s > 0.0, "time_clip_s",
                f"must be > 0, got {self.time_clip_s!r}")

    @property
    def code(self) -> int:
        return BASIS_CODES[self.kind]

    @property
    def param(self) -> float:
        if self.kind == "polynomial":
            return math.inf if self.time_clip_s is None else float(self.time_clip_s)
        return DEFAULT_WINDOW_S if self.window_s is None else float(self.window_s)

    def with_window(self, window_s: float) -> BasisConfig:
        """This basis with ``window_s`` filled in where the file left it out."""
        if self.window_s is not None:
            return self
        return dataclasses.replace(self, window_s=float(window_s))

    @property
    def size(self) -> int:
        # the count control.basis.n_basis gives the compiled kernels
        return 2 * self.order + 1 if self.kind == "fourier" else self.order + 1


@dataclass(frozen=True)
class FrequencyConfig:
    """``[law.frequency]``: the learnt frequency of a Fourier basis (off by default: the basis
    keeps the fixed fundamental ``2 pi / window_s``).

    w_min, w_max : range of the estimate [rad/s]; w_init : initial estimate [rad/s] (None: the
    basis' fixed fundamental); k : SOGI damping (band-pass width ``k w``); gain : FLL rate
    ``gamma`` [1/s]; amp_min : amplitude below which the estimate is frozen (units of the
    signal); rate_max : largest rate of the basis frequency [rad/s^2]; guard_window_s, guard_std
    [rad/s] : the convergence guard; signal : what is estimated on, ``e_w`` (the error of the
    Step-2 update), ``e`` (the tracking error of the Step-1 update) or ``disturbance`` (the
    lumped disturbance of the Step-2 error dynamics that the update compensates, which does not
    fade as the compensation converges; the law's docstring).
    """

    enabled: bool = False
    w_min: float = 2.0
    w_max: float = 30.0
    w_init: float | None = None
    k: float = 1.0
    gain: float = 0.5
    amp_min: float = 1e-4
    rate_max: float = 1.0
    guard_window_s: float = 5.0
    guard_std: float = 0.05
    signal: Literal["e_w", "e", "disturbance"] = "e_w"

    def __post_init__(self) -> None:
        require(self.w_min > 0.0, "w_min", f"must be > 0, got {self.w_min!r}")
        require(self.w_max > self.w_min, "w_max",
                f"must be > w_min = {self.w_min!r}, got {self.w_max!r}")
        require(self.w_init is None or self.w_min <= self.w_init <= self.w_max, "w_init",
                f"must be in [w_min, w_max] = [{self.w_min!r}, {self.w_max!r}], "
                f"got {self.w_init!r}")
        require(0.1 <= self.k <= 4.0, "k", f"must be in [0.1, 4], got {self.k!r}")
        require(self.gain > 0.0, "gain", f"must be > 0, got {self.gain!r}")
        require(self.amp_min > 0.0, "amp_min", f"must be > 0, got {self.amp_min!r}")
        require(self.rate_max > 0.0, "rate_max", f"must be > 0, got {self.rate_max!r}")
        require(self.guard_window_s > 0.0, "guard_window_s",
                f"must be > 0, got {self.guard_window_s!r}")
        require(self.guard_std > 0.0, "guard_std", f"must be > 0, got {self.guard_std!r}")


@dataclass(frozen=True)
class LimitsConfig:
    """``[law.limits]``: torque clamp [N m], slew limit [N m/s] (None = unlimited, the paper),
    singularity guard on the smallest singular value of the control gain."""

    tau_max: float | None = None
    tau_rate_max: float | None = None
    sigma_min: float = 1e-6

    def __post_init__(self) -> None:
        require(self.tau_max is None or self.tau_max > 0, "tau_max",
                f"must be > 0, got {self.tau_max!r}")
        require(self.tau_rate_max is None or self.tau_rate_max > 0, "tau_rate_max",
                f"must be > 0, got {self.tau_rate_max!r}")
        require(self.sigma_min >= 0, "sigma_min", f"must be >= 0, got {self.sigma_min!r}")


@dataclass(frozen=True)
class AdaptationConfig:
    """``[law.adaptation]`` (robot variants): sigma-modification rate [1/s], projection bound
    on each parameter vector's norm (None = none), restriction of the updates to the
    subspaces the inputs can act on, adaptation gain."""

    sigma: float = 0.0
    bound: float | None = None
    subspace: bool = False
    gain: float = 1.0

    def __post_init__(self) -> None:
        require(self.sigma >= 0, "sigma", f"must be >= 0, got {self.sigma!r}")
        require(self.bound is None or self.bound > 0, "bound", f"must be > 0, got {self.bound!r}")
        require(self.gain > 0, "gain", f"must be > 0, got {self.gain!r}")


@dataclass(frozen=True)
class LawConfig:
    """``[law]``: kind (registry key), adaptive or the non-adaptive baseline, integral:
    integral action on the tracking errors (``ball_robot``; with ``adaptive = false`` the
    non-adaptive ``integral`` baseline, with ``adaptive = true`` on top of the FAT terms),
    gains (the ``[law.gains]`` mapping as read, the law's typed
    ``Gains`` once checked);
    ``[law.frequency]`` the learnt frequency (hoop_robot: of its Fourier basis; ball_robot: a
    learnt pair per axis added to its basis; off by default)."""

    kind: str
    adaptive: bool = True
    integral: bool = False
    gains: Any = field(default_factory=dict)
    basis: BasisConfig = field(default_factory=BasisConfig)
    limits: LimitsConfig = field(default_factory=LimitsConfig)
    adaptation: AdaptationConfig = field(default_factory=AdaptationConfig)
    frequency: FrequencyConfig = field(default_factory=FrequencyConfig)
