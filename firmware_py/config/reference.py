"""``[reference]``: what the law tracks, and ``[reference.limits]`` of a planned path.

Plain typed tables; the path itself is planned from them at load by the law registry
(:func:`firmware_py.control.registry.check_config`, firmware_py.control.paths).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from firmware_py.config.typed import require

__all__ = ["PATH_KINDS", "PathLimits", "ReferenceConfig"]

#: reference kinds that are planar paths of the ball robot law (firmware_py.control.paths)
PATH_KINDS = ("line", "lemniscate", "waypoints", "path_file", "setpoint")


@dataclass(frozen=True)
class PathLimits:
    """``[reference.limits]``: speed [m/s], acceleration [m/s^2] and jerk [m/s^3] limits of
    a path; None derives them from the model (:func:`robot_limits`) with ``acc_share``, the
    fraction of the pendulum's acceleration at ``tilt_max`` (and of its jerk at ``dq_max``)
    a path may use; the rest is left to the feedback, slopes and disturbances."""

    speed_max: float | None = None
    acc_max: float | None = None
    jerk_max: float | None = None
    acc_share: float = 0.5

    def __post_init__(self) -> None:
        for name in ("speed_max", "acc_max", "jerk_max"):
            value = getattr(self, name)
            require(value is None or value > 0, name, f"must be > 0, got {value!r}")
        require(0 < self.acc_share <= 1, "acc_share", f"must be in (0, 1], got {self.acc_share!r}")


@dataclass(frozen=True)
class ReferenceConfig:
    """``[reference]``.

    kind "quintic" (hoop): rest-to-rest ``s_r`` from ``start`` to ``stop`` [m] in
    ``duration_s``, then held. kind "circle" (ball; "rolling" names the same reference):
    ``x_r' = A(x_r) omega_r`` with ``omega_r = omega_amp (cos(omega_rate t), -sin(omega_rate t),
    0)`` from ``x0`` (Figs 5-6). Planar paths of the ball robot law, from ``x0[0:2]``
    (firmware_py.control.paths, docs/ball-robot.md "Paths"): "line" (``length`` [m] at
    ``heading_deg``), "lemniscate" (figure-eight of half-width ``size`` [m], peak ``speed``,
    smooth start over ``ramp_s``), "waypoints" (``points`` [[x, y], ...] in m) and
    "path_file" (CSV ``file``, header ``x,y`` or ``t,x,y``, relative to the scenario file);
    ``speed`` the cruise speed [m/s], ``corner_tolerance`` how far [m] a corner blend may pass
    from a waypoint (0: stop at each), ``[reference.limits]`` the speed, acceleration and
    jerk limits (defaults from the model). "setpoint": velocity setpoints from an operator
    (``Setpoint`` frames), braking to rest when none arrives for ``timeout_s`` [s].
    """

    kind: Literal["quintic", "rolling", "circle", "line", "lemniscate", "waypoints",
                  "path_file", "setpoint"]
    start: float = 0.0
    stop: float = 1.0
    duration_s: float = 5.0
    omega_amp: float = 1.0
    omega_rate: float = math.pi / 10.0
    x0: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)
    speed: float = 0.2
    length: float = 1.0
    heading_deg: float = 0.0
    size: float = 1.0
    ramp_s: float | None = None
    points: tuple[tuple[float, float], ...] = ()
    file: str = ""
    corner_tolerance: float = 0.01
    limits: PathLimits = field(default_factory=PathLimits)
    timeout_s: float = 0.3

    def __post_init__(self) -> None:
        require(self.timeout_s > 0.0, "timeout_s", f"must be > 0, got {self.timeout_s!r}")
        require(self.duration_s > 0.0, "duration_s", f"must be > 0, got {self.duration_s!r}")
        require(abs(self.x0[3]) < 1.4, "x0",
                f"v_o = {self.x0[3]!r} too near the chart singularity |v_o| = pi/2")
