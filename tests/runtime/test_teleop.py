"""The operator's terminal tools against the in-process virtual bus: teleop's key loop
(keys injected where the terminal is read) and `firmware-py command drive --to`."""

from __future__ import annotations

import curses
from pathlib import Path

import can
import pytest

import can_protocol as cp
from firmware_py.cli import main
from firmware_py.runtime.operator import send_target, teleop_loop

BUS = cp.BusConfig()



def _flat(pairs: list[tuple[float, float]]) -> list[float]:
    """(vx, vy) pairs as one flat list: pytest.approx compares flat sequences only."""
    return [v for pair in pairs for v in pair]


def _velocities(setpoints: list) -> list[float]:
    return _flat([(g.vx, g.vy) for g in setpoints])

def _drain(bus: can.BusABC) -> list:
    rx, got = cp.Receiver(BUS), []
    while (m := bus.recv(timeout=0.2)) is not None:
        got.append(rx.decode(m))                  # rejects anything not E2E-valid in order
    return got


def test_the_setpoints_sent_are_the_ones_the_keys_ask_for_and_quitting_stops(
        tmp_path: Path) -> None:
    keys = iter(["KEY_UP", "KEY_UP", "", "KEY_LEFT", "KEY_RIGHT", "KEY_RIGHT", " ", "",
                 "KEY_DOWN", "x", "q", "KEY_UP"])
    shown: list[str] = []
    with can.Bus(interface="virtual", channel="teleop-keys", ignore_config=True) as tx, \
            can.Bus(interface="virtual", channel="teleop-keys", ignore_config=True) as rxbus:
        n = teleop_loop(tx, lambda: next(keys), shown.append, step=0.1, vmax=0.5,
                        sleep=lambda s: None, state_file=tmp_path / "op.json")
        got = _drain(rxbus)
    want = [(0.1, 0.0), (0.2, 0.0), (0.2, 0.0), (0.2, 0.1), (0.2, 0.0), (0.2, -0.1),
            (0.0, 0.0), (0.0, 0.0), (-0.1, 0.0), (-0.1, 0.0), (0.0, 0.0)]   # q: a stop
    assert n == len(got) == len(want)
    assert all(isinstance(g, cp.Setpoint) and g.mode == 0 for g in got)
    assert _velocities(got) == pytest.approx(_flat(want), abs=5e-4)    # 1 mm/s steps
    assert next(keys) == "KEY_UP"                                # nothing read after q
    assert shown[3] == "vx +0.20 m/s  vy +0.10 m/s  speed 0.22 m/s"
    assert shown[-1].startswith("stop:")


def test_teleop_sends_a_stop_when_the_loop_dies_and_keeps_the_speed_limit(
        tmp_path: Path) -> None:
    def keys():
        yield from ["KEY_UP"] * 30
        raise KeyboardInterrupt

    it = keys()
    with can.Bus(interface="virtual", channel="teleop-int", ignore_config=True) as tx, \
            can.Bus(interface="virtual", channel="teleop-int", ignore_config=True) as rxbus:
        with pytest.raises(KeyboardInterrupt):
            teleop_loop(tx, lambda: next(it), lambda s: None, step=0.05, vmax=0.3,
                        sleep=lambda s: None, state_file=tmp_path / "op.json")
        got = _drain(rxbus)
    assert len(got) == 31 and max(g.vx for g in got) == pytest.approx(0.3, abs=5e-4)
    assert (got[-1].vx, got[-1].vy) == (0.0, 0.0)


class FakeScreen:
    """What curses gives the loop: getkey raising curses.error when no key is waiting."""

    def __init__(self, keys: list[str]) -> None:
        self.keys, self.lines = list(keys), []

    def nodelay(self, flag: bool) -> None: ...
    def keypad(self, flag: bool) -> None: ...
    def erase(self) -> None: ...
    def refresh(self) -> None: ...

    def getkey(self) -> str:
        key = self.keys.pop(0)
        if key == "":
            raise curses.error("no input")
        return key

    def addstr(self, y: int, x: int, text: str) -> None:
        self.lines.append((y, text))


def test_firmware_py_teleop_reads_the_terminal_and_shows_the_speed(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))
    screen = FakeScreen(["KEY_UP", "", "KEY_LEFT", "q"])
    monkeypatch.setattr(curses, "wrapper", lambda fn: fn(screen))
    monkeypatch.setattr("firmware_py.cli._terminal", lambda: True)
    monkeypatch.setattr("time.sleep", lambda s: None)
    with can.Bus(interface="virtual", channel="teleop-cli", ignore_config=True) as rxbus:
        code = main(["teleop", "--step", "0.1", "--interface", "virtual",
                     "--channel", "teleop-cli"])
        got = _drain(rxbus)
    assert code == 0
    assert _velocities(got) == pytest.approx(
        _flat([(0.1, 0.0), (0.1, 0.0), (0.1, 0.1), (0.0, 0.0)]), abs=5e-4)
    assert (0, "arrows: velocity, space: stop, q: quit") in screen.lines
    assert (1, "vx +0.10 m/s  vy +0.10 m/s  speed 0.14 m/s") in screen.lines


def test_command_drive_to_sends_protected_target_points(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))
    monkeypatch.setattr("time.sleep", lambda s: None)
    with can.Bus(interface="virtual", channel="drive-to", ignore_config=True) as rxbus:
        assert main(["command", "drive", "--to", "1.25", "-0.5", "--speed", "0.3",
                     "--interface", "virtual", "--channel", "drive-to"]) == 0
        assert main(["command", "drive", "--to", "0", "0", "--interface", "virtual",
                     "--channel", "drive-to"]) == 0
        got = _drain(rxbus)
    assert [g.counter for g in got] == list(range(6))            # continued between calls
    assert all(isinstance(g, cp.TargetPoint) and g.node == BUS.controller for g in got)
    assert (got[0].x_m, got[0].y_m, got[0].speed) == pytest.approx((1.25, -0.5, 0.3))
    assert (got[-1].x_m, got[-1].y_m, got[-1].speed) == (0.0, 0.0, 0.0)
    assert "target point (1.25, -0.5) m" in capsys.readouterr().err
    assert main(["command", "drive", "--to", "40", "0", "--interface", "virtual",
                 "--channel", "drive-to"]) == 2
    with pytest.raises(ValueError, match="not valid"):
        with can.Bus(interface="virtual", channel="drive-to", ignore_config=True) as tx:
            send_target(tx, 0.0, 0.0, speed=1.0, state_file=tmp_path / "op.json")
