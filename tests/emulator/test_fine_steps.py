"""The emulator's compiled fine steps against its Python loop: same drives, same plant."""

from __future__ import annotations

import numpy as np
import pytest

from hil_bench.emulator.core import EmulatorCore
from hil_bench.hil.setup import scenario_with


def _emulator(monkeypatch: pytest.MonkeyPatch | None, motors: dict | None = None
              ) -> EmulatorCore:
    emu = EmulatorCore(scenario_with({"motors": motors or {}}), noise=False)
    if monkeypatch is not None:
        monkeypatch.setattr(emu.integrator, "fine_steps", lambda t, t_end: False)
    return emu


def _drive(emu: EmulatorCore, stop_commands_at: float) -> tuple[int, int]:
    """Arm at 0.01 s, command a varying torque every 2 ms until ``stop_commands_at``, run
    to 0.4 s in the emulator's 1 ms spans; (spans taken by the compiled call, spans)."""
    taken = spans = 0
    fast = emu.integrator.fine_steps
    def counting(t: float, t_end: float) -> bool:
        nonlocal taken, spans
        done = fast(t, t_end)
        taken += done
        spans += 1
        return done
    emu.integrator.fine_steps = counting
    t = 0.0
    for k in range(400):
        t = (k + 1) * 1e-3
        if k == 10:
            for d in emu.drives.models:
                d.arm(emu.t)
            emu.maybe_release(emu.t)
        if k % 2 == 0 and emu.t < stop_commands_at:
            for j, d in enumerate(emu.drives.models):
                d.command((-1.0) ** j * 2.5 * np.sin(40.0 * emu.t + j), emu.t)
        emu.integrator.integrate(t)
    return taken, spans


@pytest.mark.parametrize("motors", [{}, {"delay_s": 0.003}, {"lag_s": 0.0005}])
def test_compiled_fine_steps_equal_the_python_loop(monkeypatch: pytest.MonkeyPatch,
                                                   motors: dict) -> None:
    # commands stop at 0.2 s: the watchdog (0.05 s) trips inside a span, on the Python path
    fast, slow = _emulator(None, motors), _emulator(monkeypatch, motors)
    taken, spans = _drive(fast, 0.2)
    _drive(slow, 0.2)
    assert spans > 0 and taken > spans // 2
    if motors.get("delay_s"):
        assert taken < spans           # a delayed command inside a span: the Python loop
    np.testing.assert_allclose(fast.plant.y, slow.plant.y, rtol=1e-12, atol=1e-14)
    assert fast.plant.t == pytest.approx(slow.plant.t, abs=1e-15)
    for a, b in zip(fast.drives.models, slow.drives.models, strict=True):
        assert (a.state, a.fault) == (b.state, b.fault) == ("fault", "watchdog")
        assert a.tripped_at == pytest.approx(b.tripped_at, abs=1e-15)
        assert a.torque == b.torque == 0.0
    assert np.abs(fast.plant.y[9:13]).max() > 1e-3      # the torques did move the pendulum


def test_compiled_fine_steps_track_the_lag_before_the_trip(monkeypatch: pytest.MonkeyPatch
                                                           ) -> None:
    fast, slow = _emulator(None), _emulator(monkeypatch)
    _drive(fast, 1.0)
    _drive(slow, 1.0)
    for a, b in zip(fast.drives.models, slow.drives.models, strict=True):
        assert a.state == b.state == "closed_loop"
        assert a.torque == pytest.approx(b.torque, rel=1e-12, abs=1e-15)
        assert abs(a.torque) > 0.01
    np.testing.assert_allclose(fast.integrator.tau, slow.integrator.tau, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(fast.plant.y, slow.plant.y, rtol=1e-12, atol=1e-14)
