"""The bench's localizer (motion capture, UWB, a camera): ``[localizer_sim]``.

:class:`LocalizerModel` samples the true contact point at its own rate and delivers
each fix ``latency_s`` (+ uniform jitter) later, in its own frame
``z_L = origin + Rz(heading) p + n``, ``n ~ N(0, noise_std_m^2 I)``; a share
``dropout_fraction`` of captures is lost, a share ``outlier_fraction`` is off by
``outlier_m`` in a random direction (a marker swap, a multipath range), and no fix is
captured in the outage ``[stop_s, resume_s)``. Each fix carries its age at delivery
(what a motion-capture system reports as its frame latency) and the standard deviation
it claims (``reported_std_m``, default the true noise). Pure: times are passed in.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from firmware_py.config.typed import require

__all__ = ["LocalizerSimConfig", "LocalizerModel", "Fix"]


@dataclass(frozen=True)
class LocalizerSimConfig:
    """``[localizer_sim]``: the simulated localizer (module docstring); rates in Hz, times
    in s, lengths in m, ``heading`` in rad."""

    rate_hz: float = 50.0
    latency_s: float = 0.04
    latency_jitter_s: float = 0.0
    noise_std_m: float = 0.005
    reported_std_m: float | None = None
    dropout_fraction: float = 0.0
    outlier_fraction: float = 0.0
    outlier_m: float = 0.5
    origin: tuple[float, float] = (0.0, 0.0)
    heading: float = 0.0
    start_s: float = 0.0
    stop_s: float | None = None
    resume_s: float | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        require(1.0 <= self.rate_hz <= 1000.0, "rate_hz",
                f"must be in [1, 1000] Hz, got {self.rate_hz!r}")
        require(0.0 <= self.latency_s <= 1.0, "latency_s",
                f"must be in [0, 1] s, got {self.latency_s!r}")
        require(self.latency_jitter_s >= 0.0, "latency_jitter_s",
                f"must be >= 0, got {self.latency_jitter_s!r}")
        require(self.noise_std_m >= 0.0, "noise_std_m", f"must be >= 0, got {self.noise_std_m!r}")
        require(self.reported_std_m is None or self.reported_std_m > 0.0, "reported_std_m",
                f"must be > 0, got {self.reported_std_m!r}")
        for name in ("dropout_fraction", "outlier_fraction"):
            value = getattr(self, name)
            require(0.0 <= value < 1.0, name, f"must be in [0, 1), got {value!r}")
        require(self.outlier_m >= 0.0, "outlier_m", f"must be >= 0, got {self.outlier_m!r}")
        require(self.start_s >= 0.0, "start_s", f"must be >= 0, got {self.start_s!r}")
        require(self.stop_s is None or self.stop_s >= self.start_s, "stop_s",
                f"must be >= start_s, got {self.stop_s!r}")
        require(self.resume_s is None or (self.stop_s is not None and self.resume_s > self.stop_s),
                "resume_s", f"needs stop_s and must be after it, got {self.resume_s!r}")

    @property
    def std(self) -> float:
        """The standard deviation the fixes report [m]."""
        return self.reported_std_m if self.reported_std_m is not None else max(
            self.noise_std_m, 1e-4)


@dataclass(frozen=True)
class Fix:
    """One delivered fix: position in the localizer's frame [m], its claimed std [m], the
    capture time and age at delivery [s], whether it was made an outlier and its actual
    distance from the true point [m] (for tests and reports)."""

    x: float
    y: float
    std: float
    t_capture: float
    age: float
    outlier: bool
    error: float = 0.0


class LocalizerModel:
    """Fixes of the true contact point (module docstring)."""

    def __init__(self, cfg: LocalizerSimConfig) -> None:
        self.cfg = cfg
        self._rng = np.random.default_rng(cfg.seed)
        c, s = math.cos(cfg.heading), math.sin(cfg.heading)
        self._rot = np.array([[c, -s], [s, c]])
        self._origin = np.asarray(cfg.origin, float)
        self._period = 1.0 / cfg.rate_hz
        self._next = cfg.start_s
        self._queue: list[tuple[float, int, Fix]] = []   # by delivery time
        self.captured = 0
        self.dropped = 0
        self.outliers = 0

    def next_event(self) -> float:
        """Time [s] of the next capture or delivery."""
        due = self._queue[0][0] if self._queue else math.inf
        return min(self._next, due)

    def _capturing(self, t: float) -> bool:
        cfg = self.cfg
        if cfg.stop_s is None or t < cfg.stop_s:
            return True
        return cfg.resume_s is not None and t >= cfg.resume_s

    def step(self, t: float, p_true: np.ndarray) -> list[Fix]:
        """Advance to time ``t`` [s] with the true contact point ``p_true`` (2,) [m];
        return the fixes delivered by then. Call at least at the localizer's rate (a
        capture between two calls is taken at the later one)."""
        cfg = self.cfg
        rng = self._rng
        while t >= self._next - 1e-12:
            tc = self._next
            self._next += self._period
            if not self._capturing(tc):
                continue
            self.captured += 1
            # draws in a fixed order whatever is used, so one seed gives one noise sequence
            noise = rng.normal(0.0, 1.0, 2) * cfg.noise_std_m
            u_drop, u_out, u_lat = rng.random(3)
            direction = rng.uniform(0.0, 2.0 * math.pi)
            if u_drop < cfg.dropout_fraction:
                self.dropped += 1
                continue
            z_true = self._origin + self._rot @ np.asarray(p_true, float)
            z = z_true + noise
            outlier = u_out < cfg.outlier_fraction
            if outlier:
                self.outliers += 1
                z = z + cfg.outlier_m * np.array([math.cos(direction), math.sin(direction)])
            due = t + cfg.latency_s + u_lat * cfg.latency_jitter_s
            fix = Fix(float(z[0]), float(z[1]), cfg.std, tc, 0.0, outlier,
                      float(np.hypot(*(z - z_true))))
            bisect.insort(self._queue, (due, self.captured, fix), key=lambda e: e[:2])
        out = []
        while self._queue and self._queue[0][0] <= t + 1e-12:
            _, _, f = self._queue.pop(0)
            out.append(Fix(f.x, f.y, f.std, f.t_capture, t - f.t_capture, f.outlier,
                           f.error))
        return out
