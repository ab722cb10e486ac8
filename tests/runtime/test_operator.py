"""Operator commands keep their E2E counter between invocations."""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path

import can
import pytest

import can_protocol as cp
from firmware_py.runtime.counters import UnsafeStateDir, private_dir
from firmware_py.runtime.operator import (
    DriveInterrupted,
    default_state_file,
    send_command,
    send_setpoints,
)


def test_commands_are_accepted_in_sequence(tmp_path: Path) -> None:
    state = tmp_path / "operator.json"
    with can.Bus(interface="virtual", channel="op-test", ignore_config=True) as tx, \
            can.Bus(interface="virtual", channel="op-test", ignore_config=True) as rxbus:
        rx = cp.Receiver(cp.BusConfig())
        got = []
        for what in ("arm", "disarm", "arm", "estop", "release", "arm"):
            send_command(tx, what, state_file=state)
            got.append(rx.decode(rxbus.recv(timeout=1.0)))
        assert [g.counter for g in got if isinstance(g, cp.ArmCmd)] == [0, 1, 2, 3, 4]
        assert isinstance(got[3], cp.EStop) and got[3].reason == cp.FaultReason.OPERATOR
        with pytest.raises(ValueError, match="command"):
            send_command(tx, "launch", state_file=state)


# --- the counter file: a private folder, no link followed --------------------------------

@pytest.fixture
def home(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A home folder and no XDG_RUNTIME_DIR: where /tmp was used before."""
    monkeypatch.delenv("XDG_RUNTIME_DIR", raising=False)
    monkeypatch.delenv("XDG_STATE_HOME", raising=False)
    monkeypatch.setenv("TMPDIR", "/tmp")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    return tmp_path / "home"


def _send(what: str = "arm", state_file: Path | None = None) -> cp.ArmCmd:
    with can.Bus(interface="virtual", channel="op-safe", ignore_config=True) as tx, \
            can.Bus(interface="virtual", channel="op-safe", ignore_config=True) as rxbus:
        send_command(tx, what, state_file=state_file)
        return cp.Receiver(cp.BusConfig()).decode(rxbus.recv(timeout=1.0))


def test_the_counter_file_is_in_a_private_folder_never_in_tmp(home: Path) -> None:
    path = default_state_file()
    assert path == home / ".local" / "state" / "sphere-hil" / "operator.json"
    assert Path("/tmp") not in (path.parent, path.parent.parent)   # not a shared folder
    assert [_send().counter for _ in range(3)] == [0, 1, 2]
    assert stat.S_IMODE(path.parent.stat().st_mode) == 0o700
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert json.loads(path.read_text()) == {"arm_cmd": 3}


def test_the_runtime_folder_is_used_when_there_is_one(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))
    assert default_state_file() == tmp_path / "sphere-hil" / "operator.json"


def test_a_link_planted_at_the_counter_file_is_not_followed(home: Path) -> None:
    folder = private_dir(default_state_file().parent)
    victim = home / "precious.txt"
    victim.write_text("keep me")
    (folder / "operator.json").symlink_to(victim)
    assert _send().counter == 0                      # the link is not read either
    assert victim.read_text() == "keep me"
    assert not (folder / "operator.json").is_symlink()
    assert json.loads((folder / "operator.json").read_text()) == {"arm_cmd": 1}


@pytest.mark.parametrize("plant", ["open_mode", "link", "other_owner"])
def test_a_folder_others_control_is_not_used(home: Path, plant: str,
                                             caplog: pytest.LogCaptureFixture) -> None:
    folder = default_state_file().parent
    folder.parent.mkdir(parents=True)
    if plant == "open_mode":
        folder.mkdir(mode=0o777)
        folder.chmod(0o777)
    elif plant == "link":
        (home / "elsewhere").mkdir(mode=0o700)
        folder.symlink_to(home / "elsewhere")
    else:
        if os.getuid() != 0:
            pytest.skip("giving a folder to another user needs root")
        folder.mkdir(mode=0o700)
        os.chown(folder, 12345, 12345)
    with caplog.at_level("WARNING", logger="firmware_py.runtime.counters"):
        assert _send().counter == 0                  # the command still goes out
    assert f"{folder}: " in caplog.text and "not used for the operator's counters" in caplog.text
    assert not any(p.name.endswith(".json") for p in folder.iterdir())
    with pytest.raises(UnsafeStateDir):
        private_dir(folder)


def test_ctrl_c_during_drive_sends_a_stop_and_saves_the_counter(tmp_path: Path) -> None:
    state = tmp_path / "op.json"
    calls = []

    def sleep(s: float) -> None:
        calls.append(s)
        if len(calls) == 3:
            raise KeyboardInterrupt

    with can.Bus(interface="virtual", channel="op-int", ignore_config=True) as tx, \
            can.Bus(interface="virtual", channel="op-int", ignore_config=True) as rxbus:
        with pytest.raises(DriveInterrupted, match="sent 3 of 100 setpoint frames, then a zero "
                                                   "setpoint"):
            send_setpoints(tx, 0.3, 0.0, 5.0, state_file=state, sleep=sleep)
        rx = cp.Receiver(cp.BusConfig())
        got = []
        while (m := rxbus.recv(timeout=0.2)) is not None:
            got.append(rx.decode(m))
    assert [g.counter for g in got] == [0, 1, 2, 3]
    assert [round(g.vx, 3) for g in got] == [0.3, 0.3, 0.3, 0.0]
    assert json.loads(state.read_text()) == {"setpoint": 4}
    assert issubclass(DriveInterrupted, KeyboardInterrupt)
