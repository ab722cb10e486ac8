"""The controller's receive path by id (the intake's ``can_protocol.Router``: ``handle``
and ``handle_all`` through ``Receiver.routes``) against the receiver's general path: the
same frames out, the same rejections, the same state, also for corrupted, repeated and
foreign frames."""

from __future__ import annotations

import random

import can

import can_protocol as cp
from firmware_py.runtime.core import ControllerCore
from firmware_py.runtime.lockstep import LockstepServer
from hil_bench.hil.run import run_hil
from hil_bench.hil.setup import scenario_with


def _mutated(frames: list[can.Message], step_id: int, seed: int) -> list[can.Message]:
    """The controller's frames of a run, about one in 15 corrupted, repeated, re-typed
    or replaced by a frame of no stream (the step frames left intact: they pace both)."""
    rng = random.Random(seed)
    out = []
    for m in frames:
        r = rng.random()
        if m.arbitration_id == step_id or r > 1 / 15:
            out.append(m)
            continue
        kind = rng.randrange(5)
        data = bytearray(m.data)
        if kind == 0 and data:
            data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
            out.append(can.Message(timestamp=m.timestamp, arbitration_id=m.arbitration_id,
                                   data=data, is_extended_id=False))
        elif kind == 1:
            out += [m, m]                                      # a repeated counter
        elif kind == 2:
            out.append(can.Message(timestamp=m.timestamp, arbitration_id=m.arbitration_id,
                                   data=data, is_extended_id=True))
        elif kind == 3:
            out.append(can.Message(timestamp=m.timestamp, arbitration_id=m.arbitration_id,
                                   is_remote_frame=True, dlc=m.dlc, is_extended_id=False))
        else:
            out.append(can.Message(timestamp=m.timestamp, arbitration_id=0x5A5, data=data,
                                   is_extended_id=False))
    return out


def _snapshot(core: ControllerCore) -> tuple:
    intake = core.intake
    return (core.state, core.fault_reason, core.rx.accepted, core.rx.rejections,
            intake.q.tolist(), intake.dq.tolist(),
            None if intake.gyro is None else intake.gyro.tolist(),
            None if intake.accel is None else intake.accel.tolist(),
            dict(core.sup.last_seen), core.pending_step, intake.last_rejected_function)


def test_the_routed_receive_path_is_the_general_one() -> None:
    scenario = scenario_with({})
    res = run_hil(scenario, duration_s=1.0, noise=True, keep_frames=True)
    bus = cp.BusConfig()
    step_id = cp.frame_id(bus, cp.Function.STEP, bus.bench)
    to_controller = {cp.frame_id(bus, f, n) for f, n in (
        (cp.Function.IMU_GYRO, bus.imu), (cp.Function.IMU_ACCEL, bus.imu),
        (cp.Function.STEP, bus.bench), (cp.Function.ARM_CMD, bus.controller),
        *((cp.Function.ENCODER, n) for n in bus.motors),
        *((cp.Function.MOTOR_STATUS, n) for n in bus.motors))}
    frames = _mutated([m for m in res.frames if m.arbitration_id in to_controller], step_id, seed=5)
    routed = ControllerCore(scenario.controller)
    general = ControllerCore(scenario.controller)
    general.intake.router.routes.clear()   # every frame through the receiver's decode
    server = LockstepServer(routed)        # handle_all per step
    steps = 0
    pending: list[can.Message] = []
    for m in frames:
        out_routed = server.feed(m)
        if m.arbitration_id != step_id:
            pending.append(m)
            continue
        step = general.step_of(m)
        if step is None:
            pending.append(m)
            assert out_routed is None
            continue
        for p in pending:
            general.handle(p, step[1])
        pending.clear()
        general.handle(m, step[1])
        out_general = general.tick(step[1])
        assert [(f.arbitration_id, bytes(f.data)) for f in out_routed] == \
            [(f.arbitration_id, bytes(f.data)) for f in out_general]
        assert _snapshot(routed) == _snapshot(general)
        steps += 1
    assert steps > 400
    assert sum(routed.rx.rejections.values()) > 50      # the corrupted frames were seen
    assert routed.rx.accepted > 2000
