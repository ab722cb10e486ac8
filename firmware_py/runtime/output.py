"""Frames out of :class:`~firmware_py.runtime.core.ControllerCore` besides the per-tick
torques: status and timing, the lock-step hello, the clean-exit frames.

:class:`FrameOutput` is a base class of the core. The status and timing frames go out on
a state change and otherwise every ``[runtime] status_period_s``; the status frame
carries the state, the fault reason's code (:func:`reason_code`), the fault detail (the
function code of the stale or rejected stream, the node of a faulted drive), the overrun
count and the receiver's rejections; the timing frame the loop's compute and jitter
figures. The torque commands and the step-done frame of every period are encoded in
:meth:`ControllerCore.tick <firmware_py.runtime.core.ControllerCore.tick>` itself, where
a method call per period would be pure cost.

The state announced is the supervisor's, except that ``running`` on an operator's setpoint
reference ([reference] kind = "setpoint") with no live setpoint (none yet, or none for
the timeout: braking to rest or at rest) is announced ``holding`` (:meth:`announced_state`).
"""

from __future__ import annotations

import math
from typing import Any

import can

import can_protocol as cp
from firmware_py.config.runtime import RuntimeConfig
from firmware_py.runtime.stats import LoopStats
from firmware_py.runtime.supervisor import Supervisor

__all__ = ["FrameOutput", "reason_code"]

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
}


def reason_code(reason: str | None) -> cp.FaultReason:
    """The status frame's FaultReason code of a reason string such as ``"e2e:crc"``."""
    if reason is None:
        return cp.FaultReason.NONE
    return _REASON_PREFIX.get(reason.split(":")[0], cp.FaultReason.OTHER)


class FrameOutput:
    """The status/timing and exit frames of the controller core (a base class of
    ``ControllerCore``).

    Uses the core's ``rt``, ``tx``, ``rx``, ``sup``, ``motors``, ``loop``, ``overruns`` and
    ``_fault_detail``; owns the state set up by :meth:`_init_output`.
    """

    # set by ControllerCore.__init__
    rt: RuntimeConfig
    tx: cp.Sender
    rx: cp.Receiver
    sup: Supervisor
    motors: tuple[int, ...]
    loop: LoopStats
    overruns: int
    _fault_detail: int
    drives: Any
    estimator: object
    law: Any

    def _init_output(self) -> None:
        # the state last announced and when: the tick sends status frames on a change or
        # when the period is up (its inline test mirrors the one in :meth:`_status`)
        self._last_status = -math.inf
        self._reported_state = ""
        self._status_period = self.rt.status_period_s
        self._setpoints = getattr(self.law, "setpoints", None)

    def announced_state(self) -> str:
        """The state the status frame carries (module docstring): ``holding`` for
        ``running`` on setpoints while none is live, else the supervisor's state."""
        state = self.sup.state
        gen = self._setpoints
        if gen is not None and state == "running" and gen.state != "driving":
            return "holding"
        return state

    def hello_frames(self, now: float) -> list[can.Message]:
        """Status frames sent before the first lock-step step, so that the bench knows
        the controller is listening (they do not change the state or the torques)."""
        self._reported_state = ""
        return self._status(now)

    def shutdown_frames(self, now: float) -> list[can.Message]:
        """Frames for a clean exit: zero torque (IDLE) and disarm the drives."""
        self.sup.disarm()
        return self.drives.shutdown_frames(now)

    def _status(self, now: float) -> list[can.Message]:
        state = self.announced_state()
        if state == self._reported_state and now - self._last_status < self.rt.status_period_s:
            return []
        self._reported_state = state
        self._last_status = now
        rejected = sum(self.rx.rejections.values())
        s = self.loop
        return [
            self.tx.controller_status(cp.ControllerState[state.upper()],
                                      reason_code(self.sup.fault_reason),
                                      fault_detail=self._fault_detail if state == "fault" else 0,
                                      overruns=self.overruns, frames_rejected=rejected,
                                      timestamp=now,
                                      degraded=getattr(self.estimator, "degraded", False)),
            self.tx.controller_timing(s.compute_p50_us, s.compute_p99_us, s.compute_max_us,
                                      s.jitter_max_us, timestamp=now),
        ]
