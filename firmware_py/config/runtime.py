"""The ``[runtime]`` table: control rate, timing mode, fault thresholds, final limits.

Built from TOML with :func:`firmware_py.config.typed.build`; errors name the key.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from can_protocol.codecs import signal_range
from can_protocol.ids import Function
from firmware_py.config.typed import require

__all__ = ["RuntimeConfig"]


@dataclass(frozen=True)
class RuntimeConfig:
    """Controller-process settings (docs/api-runtime.md, ``[runtime]``).

    rate_hz : control rate [Hz]; timing : ``"realtime"`` (wall clock) or ``"lockstep"``
    (virtual time from the bench's step frames); stale_periods : a sensor stream with
    no accepted frame for more than this many periods is stale; e2e_reject_limit /
    e2e_window_periods : more rejections than the limit within the window is a fault;
    overrun_limit : overruns in a row that fault; torque_limit_nm [N m] and
    slew_limit_nm_per_s [N m/s] : the final clamp applied after the law (no larger than
    the DBC's TorqueCmd ``Torque`` range, so that every clamped torque can be sent);
    status_period_s : controller status period [s]; motor_heartbeat_timeout_s : motor
    status silence that faults, 0 disables; sched_fifo_priority (0 = off), mlockall,
    cpu_affinity : optional real-time hardening; estimator : ``"ekf"`` (the shell EKF) or
    ``"passthrough"`` (gyro integrated, no filtering; for noise-free comparisons);
    collector : ``"frozen"`` (the start-up heap frozen, automatic passes off, young passes
    in the period's slack, full ones only without torque:
    :mod:`can_protocol.collector`) or ``"python"`` (CPython's automatic collector
    as it is, for comparison); gc_young_limit : generation-0 count above which the
    ``"frozen"`` policy runs a young pass.
    """

    rate_hz: float = 500.0
    timing: Literal["realtime", "lockstep"] = "realtime"
    stale_periods: int = 3
    e2e_reject_limit: int = 2
    e2e_window_periods: int = 50
    overrun_limit: int = 5
    torque_limit_nm: float = 3.0
    slew_limit_nm_per_s: float = 500.0
    status_period_s: float = 0.1
    motor_heartbeat_timeout_s: float = 0.5
    sched_fifo_priority: int = 0
    mlockall: bool = False
    cpu_affinity: tuple[int, ...] = ()
    estimator: Literal["ekf", "passthrough"] = "ekf"
    collector: Literal["frozen", "python"] = "frozen"
    gc_young_limit: int = 2000

    def __post_init__(self) -> None:
        require(0.0 < self.rate_hz <= 10_000.0, "rate_hz",
                f"must be in (0, 10000], got {self.rate_hz!r}")
        require(self.stale_periods >= 1, "stale_periods",
                f"must be >= 1, got {self.stale_periods!r}")
        require(self.e2e_reject_limit >= 0, "e2e_reject_limit",
                f"must be >= 0, got {self.e2e_reject_limit!r}")
        require(self.e2e_window_periods >= 1, "e2e_window_periods",
                f"must be >= 1, got {self.e2e_window_periods!r}")
        require(self.overrun_limit >= 1, "overrun_limit",
                f"must be >= 1, got {self.overrun_limit!r}")
        require(self.torque_limit_nm > 0.0, "torque_limit_nm",
                f"must be > 0, got {self.torque_limit_nm!r}")
        low, high = signal_range(Function.TORQUE_CMD, "Torque")
        carried = min(-low, high)
        require(self.torque_limit_nm <= carried, "torque_limit_nm",
                f"{self.torque_limit_nm!r} N m is more than the bus carries: the DBC's "
                f"TorqueCmd Torque signal spans {low:g}..{high:g} N m")
        require(self.slew_limit_nm_per_s > 0.0, "slew_limit_nm_per_s",
                f"must be > 0, got {self.slew_limit_nm_per_s!r}")
        require(self.status_period_s > 0.0, "status_period_s",
                f"must be > 0, got {self.status_period_s!r}")
        require(self.motor_heartbeat_timeout_s >= 0.0, "motor_heartbeat_timeout_s",
                f"must be >= 0, got {self.motor_heartbeat_timeout_s!r}")
        require(0 <= self.sched_fifo_priority <= 99, "sched_fifo_priority",
                f"must be in [0, 99], got {self.sched_fifo_priority!r}")
        require(all(c >= 0 for c in self.cpu_affinity), "cpu_affinity", "CPU ids must be >= 0")
        require(self.gc_young_limit >= 1, "gc_young_limit",
                f"must be >= 1, got {self.gc_young_limit!r}")

    @property
    def period_s(self) -> float:
        """Control period [s]."""
        return 1.0 / self.rate_hz
