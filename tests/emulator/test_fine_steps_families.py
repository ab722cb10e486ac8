"""The moteus servos and ODrive axes in the emulator's compiled fine steps against its
Python loop: the same plant state bit for bit."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import can_protocol.moteus as mo
import can_protocol.odrive as od
from hil_bench.emulator.core import EmulatorCore
from hil_bench.scenario import load_scenario

_SCENARIOS = Path(__file__).resolve().parents[2] / "hil_bench" / "scenarios"


def _emulator(name: str, monkeypatch: pytest.MonkeyPatch | None) -> EmulatorCore:
    emu = EmulatorCore(load_scenario(_SCENARIOS / name), noise=False)
    if monkeypatch is not None:
        monkeypatch.setattr(emu.integrator, "fine_steps", lambda t, t_end: False)
    return emu


def _counting(emu: EmulatorCore) -> list[int]:
    """[spans taken by the compiled call, spans], counted from now on."""
    counts = [0, 0]
    fast = emu.integrator.fine_steps

    def counting(t: float, t_end: float) -> bool:
        done = fast(t, t_end)
        counts[0] += done
        counts[1] += 1
        return done

    emu.integrator.fine_steps = counting
    return counts


def _drive_moteus(emu: EmulatorCore, stop_commands_at: float
                  ) -> tuple[int, int, list[bytes]]:
    """Torque commands with the query to both servos every 2 ms from 0.01 s until
    ``stop_commands_at``, run to 0.4 s in 1 ms spans; (spans taken by the compiled call,
    spans, the replies' data)."""
    counts = _counting(emu)
    joints = emu.scenario.drives.joints
    commands = [mo.TorqueCommand(j.torque_limit_nm, j.watchdog_timeout_s) for j in joints]
    replies = []
    for k in range(400):
        if k >= 10 and k % 2 == 0 and emu.t < stop_commands_at:
            for j, (jd, cmd) in enumerate(zip(joints, commands, strict=True)):
                tau = (-1.0) ** j * 0.35 * np.sin(40.0 * emu.t + j)
                msg = mo.message(mo.arbitration_id(jd.node, 0, reply=True),
                                 cmd.data(float(tau)), timestamp=emu.t)
                emu.handle(msg, emu.t)
        replies += [bytes(m.data) for m in emu.advance((k + 1) * 1e-3)]
    return counts[0], counts[1], replies


def test_moteus_fine_steps_equal_the_python_loop(monkeypatch: pytest.MonkeyPatch) -> None:
    # commands stop at 0.2 s: the watchdog (0.05 s) latches the timeout mode inside a span,
    # whose zero-velocity damping is the Python loop's
    fast = _emulator("hil_demo_moteus.toml", None)
    slow = _emulator("hil_demo_moteus.toml", monkeypatch)
    taken, spans, fast_replies = _drive_moteus(fast, 0.2)
    _, _, slow_replies = _drive_moteus(slow, 0.2)
    assert spans > 0 and spans // 2 < taken < spans
    assert fast_replies == slow_replies and len(fast_replies) > 100
    assert fast.plant.y.tobytes() == slow.plant.y.tobytes()
    assert fast.plant.t == slow.plant.t
    for a, b in zip(fast.drives.servos, slow.drives.servos, strict=True):
        assert a.mode == b.mode == mo.Mode.TIMEOUT
        assert a.tripped_at == b.tripped_at
        assert a.torque_motor == b.torque_motor
    assert np.abs(fast.plant.y[9:13]).max() > 1e-3      # the torques did move the pendulum


def _drive_odrive(emu: EmulatorCore, stop_commands_at: float) -> tuple[int, int]:
    """Both axes in closed loop, torque control, from 0.01 s; an input torque every 2 ms
    until ``stop_commands_at``; run to 0.4 s in 1 ms spans (frames out dropped)."""
    counts = _counting(emu)
    for k in range(400):
        if k == 10:
            for ax in emu.drives.axes:
                ax.set_controller_mode(od.ControlMode.TORQUE_CONTROL, od.InputMode.PASSTHROUGH)
                ax.set_axis_state(od.AxisState.CLOSED_LOOP_CONTROL, emu.t)
            emu.maybe_release(emu.t)
        if k >= 10 and k % 2 == 0 and emu.t < stop_commands_at:
            for j, ax in enumerate(emu.drives.axes):
                ax.set_input_torque(float((-1.0) ** j * 0.35 * np.sin(40.0 * emu.t + j)), emu.t)
        emu.advance((k + 1) * 1e-3)
    return counts[0], counts[1]


def test_odrive_fine_steps_equal_the_python_loop(monkeypatch: pytest.MonkeyPatch) -> None:
    # commands stop at 0.2 s: the watchdog trips inside a span, on the Python path
    fast = _emulator("hil_demo_odrive.toml", None)
    slow = _emulator("hil_demo_odrive.toml", monkeypatch)
    taken, spans = _drive_odrive(fast, 0.2)
    _drive_odrive(slow, 0.2)
    assert spans > 0 and spans // 2 < taken < spans
    assert fast.plant.y.tobytes() == slow.plant.y.tobytes()
    assert fast.plant.t == slow.plant.t
    for a, b in zip(fast.drives.axes, slow.drives.axes, strict=True):
        assert a.axis_state == b.axis_state == od.AxisState.IDLE
        assert a.tripped_at == b.tripped_at is not None
        assert a.torque_motor == b.torque_motor
    assert np.abs(fast.plant.y[9:13]).max() > 1e-3      # the torques did move the pendulum
