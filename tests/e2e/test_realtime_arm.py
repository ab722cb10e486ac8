"""The operator's arm in a real-time run is repeated until the controller runs.

``ArmOperator`` on its own (states in, frames out), and the emulator process's real-time
shell (``run_emulator``, what ``hil-bench emulate --realtime`` runs) on python-can's
virtual bus against a stand-in controller that ignores the first arm and drops back to
``waiting_for_sensors`` after it, as the real-time controller did in a guest run.
"""

from __future__ import annotations

import logging
import threading
import time

import pytest

import can_protocol as cp
from can_protocol.codecs import decode_payload
from can_protocol.ids import split_frame_id
from firmware_py.runtime.bus import make_bus
from hil_bench.hil.arming import ArmOperator
from hil_bench.hil.emulate import run_emulator
from hil_bench.hil.setup import scenario_with

S = cp.ControllerState


def _operator(**kw) -> ArmOperator:
    bus = cp.BusConfig()
    return ArmOperator(cp.Sender(bus, own_node=bus.bench), bus.controller, **kw)


def test_arm_repeats_while_ready_and_stops_when_running() -> None:
    op = _operator(repeat_s=0.2, deadline_s=10.0)
    assert op.frames(None, 0.0) == [] and op.frames(S.WAITING_FOR_SENSORS, 0.1) == []
    assert len(op.frames(S.READY, 0.2)) == 1
    assert op.frames(S.READY, 0.3) == []                    # not before repeat_s
    assert op.frames(S.WAITING_FOR_SENSORS, 0.45) == []     # only while READY
    assert len(op.frames(S.READY, 0.5)) == 1
    assert op.sent == 2 and op.outcome is None
    assert op.frames(S.RUNNING, 0.6) == [] and op.outcome == "running"
    assert op.frames(S.READY, 5.0) == [] and op.sent == 2   # done: a disarm is not undone


def test_arm_stops_at_a_fault_or_the_deadline(caplog) -> None:
    op = _operator()
    op.frames(S.READY, 0.0)
    with caplog.at_level(logging.ERROR):
        assert op.frames(S.FAULT, 0.1) == []
    assert op.outcome == "fault" and "not seen RUNNING (fault, state FAULT)" in caplog.text
    op = _operator(repeat_s=0.2, deadline_s=1.1)
    frames = [f for k in range(8) for f in op.frames(S.READY, 0.25 * k)]
    assert op.outcome == "deadline" and len(frames) == op.sent == 5   # 0.0 .. 1.0 s
    arm = [decode_payload(*split_frame_id(cp.BusConfig(), f.arbitration_id), bytes(f.data))
           for f in frames]
    assert {a.command for a in arm} == {cp.ArmCommand.ARM}
    assert len({a.counter for a in arm}) == 5               # E2E counter advances


@pytest.mark.slow
def test_the_emulator_rearms_a_controller_that_missed_the_first_arm(caplog) -> None:
    scenario = scenario_with({"sim": {"plant_hz": 500.0}})
    cfg = scenario.bus or cp.BusConfig()
    tx = cp.Sender(cfg, own_node=cfg.controller)
    chan = f"arm-{id(scenario)}"
    stop = threading.Event()
    errors: list[BaseException] = []

    def emulator() -> None:
        try:
            with make_bus("virtual", chan) as bus:
                run_emulator(scenario, bus, lockstep=False, stop=stop, duration_s=60.0,
                             startup_timeout_s=120.0)
        except BaseException as exc:  # noqa: BLE001 - reported by the test
            errors.append(exc)

    arms: list[tuple[float, str]] = []
    state = S.READY
    with caplog.at_level(logging.INFO, logger="hil_bench.hil.arming"), \
            make_bus("virtual", chan) as bus:
        th = threading.Thread(target=emulator, daemon=True)
        th.start()
        assert bus.recv(timeout=600.0) is not None, "the emulator sent nothing"
        t0 = time.monotonic()
        back_ready = running_since = None
        next_status = 0.0
        while time.monotonic() - t0 < 30.0:
            now = time.monotonic() - t0
            if now >= next_status:                 # the controller's 50 Hz heartbeat
                bus.send(tx.controller_status(state, cp.FaultReason.NONE))
                next_status = now + 0.02
            if back_ready is not None and now >= back_ready:
                state, back_ready = S.READY, None
            if running_since is not None and now - running_since > 1.0:
                break
            msg = bus.recv(timeout=0.005)
            split = None if msg is None else split_frame_id(cfg, msg.arbitration_id)
            if split is None or split != (cp.Function.ARM_CMD, cfg.controller):
                continue
            arms.append((now, state.name))
            if len(arms) == 1:        # missed: sensors late, back to waiting for 0.1 s
                state, back_ready = S.WAITING_FOR_SENSORS, now + 0.1
            elif state == S.READY:
                state, running_since = S.RUNNING, now
        stop.set()
        th.join(timeout=60)
    assert not errors, errors
    assert running_since is not None, f"never re-armed: {arms}"
    # the second arm came once the controller was READY again, and none after RUNNING
    assert len(arms) == 2 and arms[1][1] == "READY"
    assert arms[1][0] - arms[0][0] >= 0.1
    assert "controller RUNNING" in caplog.text and "after 2 arm command(s)" in caplog.text
