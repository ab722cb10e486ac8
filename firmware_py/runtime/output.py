"""The controller's status and setpoint reporter: what the controller announces of itself,
and the operator's live setpoints on the law's clock.

:class:`StatusReporter` sends the status and timing frames on a state change and otherwise
every ``[runtime] status_period_s``; the status frame carries the state, the fault
reason's code (:func:`reason_code`), the fault detail (the function code of the stale or
rejected stream, the node of a faulted drive), the overrun count and the receiver's
rejections; the timing frame the loop's compute and jitter figures. The torque commands
and the step-done frame of every period are encoded in
:meth:`ControllerCore.tick <firmware_py.runtime.core.ControllerCore.tick>` itself.

It owns the law's live setpoints when the reference is an operator's ([reference] kind =
"setpoint"): it takes the Setpoint and TargetPoint frames while running, advances the
generator before each law step, logs each change of its state once, and announces
``running`` without a live setpoint (none yet, or none for the timeout: braking to rest
or at rest) as ``holding`` (:meth:`StatusReporter.announced_state`). Times of the law are
counted from :attr:`StatusReporter.run_start`, the release of the last run.
"""

from __future__ import annotations

import logging
import math
from typing import Any

import can

import can_protocol as cp
from firmware_py.runtime.stats import LoopStats
from firmware_py.runtime.supervisor import Supervisor

__all__ = ["StatusReporter", "reason_code"]

# the core's logger: the controller's records under one name, whichever part writes them
log = logging.getLogger("firmware_py.runtime.core")

_REASON_PREFIX = {
    "estop": cp.FaultReason.ESTOP, "sensor_stale": cp.FaultReason.SENSOR_STALE,
    "e2e": cp.FaultReason.E2E, "estimator_nonfinite": cp.FaultReason.ESTIMATOR_NONFINITE,
    "estimator": cp.FaultReason.ESTIMATOR_NONFINITE,
    "law_nonfinite": cp.FaultReason.LAW_NONFINITE, "singularity": cp.FaultReason.SINGULARITY,
    "bus_error": cp.FaultReason.BUS_ERROR, "overrun": cp.FaultReason.OVERRUN,
    "motor_fault": cp.FaultReason.MOTOR_FAULT, "law_fault": cp.FaultReason.OTHER,
    "law_error": cp.FaultReason.OTHER,
    # the drive families' own faults (firmware_py.drives): detail = the drive's node
    "drive_fault": cp.FaultReason.MOTOR_FAULT, "drive_state": cp.FaultReason.MOTOR_FAULT,
    "drive_stale": cp.FaultReason.MOTOR_FAULT, "drive_conflict": cp.FaultReason.MOTOR_FAULT,
    "drive_version": cp.FaultReason.MOTOR_FAULT, "drive_value": cp.FaultReason.MOTOR_FAULT,
    "localizer_stale": cp.FaultReason.SENSOR_STALE,
    # authentication (firmware_py.runtime.auth): a failed stream window, refused frames
    "auth": cp.FaultReason.AUTH,
}


def reason_code(reason: str | None) -> cp.FaultReason:
    """The status frame's FaultReason code of a reason string such as ``"e2e:crc"``."""
    if reason is None:
        return cp.FaultReason.NONE
    return _REASON_PREFIX.get(reason.split(":")[0], cp.FaultReason.OTHER)


class StatusReporter:
    """Status/timing frames and the live setpoints of one controller (module docstring).

    Parameters
    ----------
    status_period_s : the longest time between two status frames [s].
    tx : the controller's sender.
    rx : the controller's receiver (its rejection count goes into the status frame).
    sup : the supervisor whose state and fault reason are announced.
    controller : the controller's node (the setpoint frames addressed to it are taken).
    setpoints : the law's setpoint generator (``law.setpoints``), or None.
    estimator : its ``degraded`` flag, when it has one, goes into the status frame.
    """

    def __init__(self, status_period_s: float, tx: cp.Sender, rx: cp.Receiver,
                 sup: Supervisor, controller: int, setpoints: Any, estimator: object) -> None:
        self._tx, self._rx, self._sup = tx, rx, sup
        self._controller = controller
        self._estimator = estimator
        #: the law's setpoint generator, or None (a reference that is not the operator's)
        self.setpoints = setpoints
        #: law time 0 [s]: the release of the last run
        self.run_start = 0.0
        #: the status frame's fault detail while in ``fault``
        self.fault_detail = 0
        # the state last announced and when
        self._last_status = -math.inf
        self._reported_state = ""
        self._status_period = status_period_s
        self._setpoint_logged = ""

    # -- the frames ---------------------------------------------------------------------
    def announced_state(self) -> str:
        """The state the status frame carries (module docstring): ``holding`` for
        ``running`` on setpoints while none is live, else the supervisor's state."""
        state = self._sup.state
        gen = self.setpoints
        if gen is not None and state == "running" and gen.state != "driving":
            return "holding"
        return state

    def due(self, now: float) -> bool:
        """Whether :meth:`status` has frames at ``now`` (a change, or the period is up);
        a test without building a list, for the tick that sends none."""
        state = self._sup.state
        if self.setpoints is not None:
            state = self.announced_state()
        return state != self._reported_state or not now - self._last_status < self._status_period

    def status(self, now: float, loop: LoopStats, overruns: int) -> list[can.Message]:
        """The status and timing frames when due (:meth:`due`), else none."""
        state = self.announced_state()
        if state == self._reported_state and now - self._last_status < self._status_period:
            return []
        self._reported_state = state
        self._last_status = now
        rejected = sum(self._rx.rejections.values())
        s, tx = loop, self._tx
        return [
            tx.controller_status(cp.ControllerState[state.upper()],
                                 reason_code(self._sup.fault_reason),
                                 fault_detail=self.fault_detail if state == "fault" else 0,
                                 overruns=overruns, frames_rejected=rejected, timestamp=now,
                                 degraded=getattr(self._estimator, "degraded", False)),
            tx.controller_timing(s.compute_p50_us, s.compute_p99_us, s.compute_max_us,
                                 s.jitter_max_us, timestamp=now),
        ]

    def hello(self, now: float, loop: LoopStats, overruns: int) -> list[can.Message]:
        """The status frames whatever was announced before (the lock-step hello)."""
        self._reported_state = ""
        return self.status(now, loop, overruns)

    # -- the live setpoints -------------------------------------------------------------
    def start(self, now: float) -> None:
        """A run is released at ``now``: law time starts, the setpoints from rest."""
        self.run_start = now
        gen = self.setpoints
        if gen is not None:
            gen.reset()
            self._setpoint_logged = gen.state

    def advance(self, t: float) -> None:
        """The generator to law time ``t`` [s], before the law's step; each change of its
        state once in the log (HOLDING on the bus)."""
        gen = self.setpoints
        gen.advance(t)
        state = gen.state
        if state == self._setpoint_logged:
            return
        self._setpoint_logged = state
        if state == "driving":
            log.info("setpoints: driving at t = %.3f s", t)
        elif state == "braking":
            log.info("setpoints: none for %.2f s at t = %.3f s: braking to rest (holding)",
                     gen.timeout_s, t)
        else:
            log.info("setpoints: at rest, holding at t = %.3f s", t)

    def handlers(self) -> dict[type, Any]:
        """The intake's handlers of the operator's Setpoint and TargetPoint frames."""
        return {cp.Setpoint: self._take_setpoint, cp.TargetPoint: self._take_target}

    def _take_setpoint(self, value: cp.Setpoint, now: float) -> None:
        # velocity setpoints drive the law while running only (the law's clock starts at
        # the release); other modes are reserved
        gen = self.setpoints
        if (gen is not None and value.node == self._controller and value.mode == 0
                and self._sup.state == "running"):
            gen.command(now - self.run_start, value.vx, value.vy)

    def _take_target(self, value: cp.TargetPoint, now: float) -> None:
        # a target point for the same law, while running only (a destination: no timeout)
        gen = self.setpoints
        if gen is not None and value.node == self._controller and self._sup.state == "running":
            gen.target(now - self.run_start, value.x_m, value.y_m, value.speed)
