"""The operator's arm in a real-time run: repeated until the controller runs.

One arm command, sent once when the controller first says READY, is lost whenever the
controller leaves READY before the frame is handled (between two slow sensor frames it
drops back to ``waiting_for_sensors``, and an arm is taken only in READY): in one guest
run the controller stayed READY for the whole run. An operator watches the status and
presses arm again. :class:`ArmOperator` does that for the emulator process's real-time
mode (``hil-bench emulate --realtime``): it sends ARM while the controller's last status
is READY, at most every ``repeat_s``, until a status shows RUNNING (armed), FAULT (no
more arms: refused for a reason, or armed and faulted between two 10 Hz status frames,
which the controller's log tells apart), or ``deadline_s`` has passed; then it logs the
outcome. Lock-step runs keep the emulator's single arm (their traces are
deterministic and replayed bit-exact). Pure logic: the caller sends the frames.
"""

from __future__ import annotations

import logging

import can

import can_protocol as cp

__all__ = ["ArmOperator"]

log = logging.getLogger(__name__)

_S = cp.ControllerState


class ArmOperator:
    """ARM to ``controller`` through ``tx`` (an E2E sender) until RUNNING, FAULT or the
    deadline.

    ``outcome`` is None while it is still trying, then ``"running"``, ``"fault"`` or
    ``"deadline"``; ``sent`` counts the arm commands.
    """

    def __init__(self, tx: cp.Sender, controller: int, *, repeat_s: float = 0.2,
                 deadline_s: float = 60.0) -> None:
        self.tx, self.controller = tx, controller
        self.repeat_s, self.deadline_s = repeat_s, deadline_s
        self.sent = 0
        self.outcome: str | None = None
        self._next = 0.0

    def frames(self, state: cp.ControllerState | None, now: float) -> list[can.Message]:
        """The arm frames due at ``now`` [s] given the controller's last reported state."""
        if self.outcome is not None:
            return []
        if state == _S.RUNNING:
            return self._done("running", now, state)
        if state == _S.FAULT:
            return self._done("fault", now, state)
        if now > self.deadline_s:
            return self._done("deadline", now, state)
        if state != _S.READY or now < self._next:
            return []
        self.sent += 1
        self._next = now + self.repeat_s
        return [self.tx.arm_cmd(self.controller, cp.ArmCommand.ARM, timestamp=now)]

    def _done(self, outcome: str, now: float, state: cp.ControllerState | None) -> list:
        self.outcome = outcome
        said = "never heard" if state is None else state.name
        if outcome == "running":
            log.info("operator: controller RUNNING at t=%.3f s after %d arm command(s)",
                     now, self.sent)
        else:
            log.error("operator: controller not seen RUNNING (%s, state %s) at t=%.3f s "
                      "after %d arm command(s)", outcome, said, now, self.sent)
        return []
