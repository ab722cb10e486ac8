"""The controller's state machine and fault monitor (pure: time comes in as arguments).

States (docs/api-runtime.md)::

    boot -> waiting_for_sensors -> ready -> armed -> running
                 ^                   |                  |
                 +--- sensor lost ---+      any fault -> fault   (latched)
                                            E-stop    -> estop   (latched)

``ready`` is disarmed with zero torque. Arming needs an explicit arm command while every
sensor stream is fresh. A fault latches until an explicit re-arm (with fresh sensors) or
disarm; an E-stop latches until released. The first fault reason is kept.
"""

from __future__ import annotations

import logging
import math
from collections import deque

__all__ = ["Supervisor", "STATES", "TORQUE_STATES"]

log = logging.getLogger(__name__)

#: the controller's own pauses remembered for the streams' ages (:meth:`Supervisor.paused`)
_PAUSES_KEPT = 64

STATES: tuple[str, ...] = ("boot", "waiting_for_sensors", "ready", "armed", "running",
                           "fault", "estop")
#: States in which the law's torque reaches the motors.
TORQUE_STATES: frozenset[str] = frozenset({"running"})


class Supervisor:
    """Freshness of each sensor stream, E2E rejection window, overruns, state.

    Parameters
    ----------
    streams : names of the sensor streams that must all be fresh (e.g. ``"imu"``).
    period_s : control period [s].
    stale_periods : a stream older than ``stale_periods * period_s`` is stale, its age
        counted over the time the controller was running to hear it (:meth:`paused`).
    e2e_reject_limit, e2e_window_periods : more rejections than the limit within the
        window (in periods) is a fault.
    overrun_limit : this many overruns in a row is a fault.
    """

    def __init__(self, streams: tuple[str, ...], period_s: float, stale_periods: int = 3,
                 e2e_reject_limit: int = 2, e2e_window_periods: int = 50,
                 overrun_limit: int = 5) -> None:
        self.streams = streams
        self.period_s = period_s
        # a hair of slack so that a frame exactly stale_periods old is still fresh
        self.stale_s = stale_periods * period_s * (1.0 + 1e-9)
        self.e2e_reject_limit = e2e_reject_limit
        self.e2e_window_s = e2e_window_periods * period_s
        self.overrun_limit = overrun_limit
        self.state = "boot"
        self.fault_reason: str | None = None
        self.last_seen: dict[str, float] = {s: -math.inf for s in streams}
        self._rejections: deque[tuple[float, str]] = deque()
        self.rejections_total = 0
        self.overruns_in_row = 0
        # (end, length) of the controller's own recent pauses [s] (:meth:`paused`)
        self._pauses: deque[tuple[float, float]] = deque(maxlen=_PAUSES_KEPT)
        self.transitions = 0

    # -- inputs -------------------------------------------------------------------------
    def accepted(self, stream: str, now: float) -> None:
        """A frame of ``stream`` passed the E2E checks at ``now``."""
        self.last_seen[stream] = now

    def rejected(self, why: str, now: float) -> None:
        """A frame was rejected by the E2E receiver for reason ``why``."""
        self._rejections.append((now, why))
        self.rejections_total += 1

    def overrun(self, happened: bool) -> None:
        """The shell reports whether the last period overran."""
        self.overruns_in_row = self.overruns_in_row + 1 if happened else 0

    def paused(self, length_s: float, now: float) -> None:
        """The controller itself did not run for ``length_s`` [s] before ``now`` (the real-
        time loop woke that much later than its period: a page fault, a neighbour, the
        hypervisor).

        A stream's silence during such a pause says nothing of the stream: its frames
        sent meanwhile wait in the receive queue and are read first, and where nothing
        waits, the pause stopped the sender as well (both on one stalled computer, the
        in-process demo). So a stream's age excludes the controller's pauses: a stream is
        stale after ``stale_periods`` of the controller's running time without a frame,
        as it is without pauses, and a stream that died during one is found stale that
        long after the controller resumed. The drives' own watchdog covers the pause
        itself. Lock-step runs never pause.
        """
        if length_s > 0.0:
            self._pauses.append((now, length_s))

    def stale_streams(self, now: float) -> list[str]:
        """Streams with no accepted frame for longer than the stale limit (over the time
        the controller was running, :meth:`paused`)."""
        seen = self.last_seen
        limit = self.stale_s
        stale = [s for s in self.streams if now - seen[s] > limit]
        if stale and self._pauses:
            stale = [s for s in stale if now - seen[s] - self._paused_since(seen[s]) > limit]
        return stale

    def _paused_since(self, since: float) -> float:
        """Total length of the controller's pauses after ``since`` [s]."""
        total = 0.0
        for end, length in self._pauses:
            if end > since:
                total += end - max(end - length, since)
        return total

    # -- commands -----------------------------------------------------------------------
    def arm(self, now: float) -> bool:
        """Explicit arm command; returns whether it was accepted."""
        if self.state == "estop":
            log.warning("arm refused: E-stop latched (release it first)")
            return False
        stale = self.stale_streams(now)
        if stale:
            log.warning("arm refused: sensors not fresh (%s)", ", ".join(stale))
            return False
        if self.state in ("ready", "fault"):
            if self.state == "fault":
                log.warning("re-armed after fault %s", self.fault_reason)
            self.fault_reason = None
            self._rejections.clear()
            self.overruns_in_row = 0
            self._set("armed")
            return True
        log.warning("arm refused in state %s", self.state)
        return False

    def disarm(self) -> None:
        """Explicit disarm: back to zero torque; clears a fault (not an E-stop)."""
        if self.state in ("armed", "running", "fault"):
            self.fault_reason = None
            self._rejections.clear()
            self._set("ready")

    def estop(self) -> None:
        """E-stop: zero torque, latched until :meth:`release`."""
        if self.state != "estop":
            self.fault_reason = "estop"
            log.error("E-stop")
            self._set("estop")

    def release(self) -> None:
        """Release the E-stop: the controller waits for fresh sensors and an arm command."""
        if self.state == "estop":
            self.fault_reason = None
            self._set("waiting_for_sensors")

    def fault(self, reason: str) -> None:
        """Enter ``fault`` with ``reason`` unless already faulted or E-stopped."""
        if self.state in ("fault", "estop"):
            return
        self.fault_reason = reason
        log.error("fault: %s (state %s)", reason, self.state)
        self._set("fault")

    # -- once per tick ------------------------------------------------------------------
    def update(self, now: float) -> list[str]:
        """Advance the state machine at the start of a tick at ``now``.

        Returns the stale streams it judged by (:meth:`stale_streams`; empty in
        ``fault`` and ``estop``, where freshness is not checked), so that the caller
        needs no second pass over the table.
        """
        rejections = self._rejections
        while rejections and now - rejections[0][0] > self.e2e_window_s:
            rejections.popleft()
        if self.state == "boot":
            self._set("waiting_for_sensors")
        state = self.state
        if state == "fault" or state == "estop":
            return []
        stale = self.stale_streams(now)
        if state == "armed" or state == "running":
            if stale:
                self.fault(f"sensor_stale:{stale[0]}")
                return stale
            if self.overruns_in_row >= self.overrun_limit:
                self.fault("overrun")
                return stale
        if state != "waiting_for_sensors" and len(rejections) > self.e2e_reject_limit:
            why = rejections[-1][1]
            self.fault(f"{'auth' if why.startswith('auth_') else 'e2e'}:{why}")
            return stale
        if state == "waiting_for_sensors" and not stale:
            self._set("ready")
        elif state == "ready" and stale:
            log.warning("sensors lost while disarmed (%s)", ", ".join(stale))
            self._set("waiting_for_sensors")
        return stale

    def start_running(self) -> None:
        """``armed -> running`` once the law has been reset."""
        if self.state == "armed":
            self._set("running")

    def _set(self, state: str) -> None:
        if state != self.state:
            log.info("state %s -> %s", self.state, state)
            self.state = state
            self.transitions += 1
