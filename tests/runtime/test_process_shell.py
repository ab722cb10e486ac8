"""The process shell of both bus processes: stop signals, recorder, clean-up."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import can
import pytest

from can_protocol.shell import STOP_SIGNALS, process_shell


@pytest.fixture
def own_handlers():
    """Known handlers on the stop signals for the test, the test runner's back after."""
    calls: list[int] = []

    def handler(signum, frame):
        calls.append(signum)

    saved = {sig: signal.signal(sig, handler) for sig in STOP_SIGNALS}
    yield handler, calls
    for sig, previous in saved.items():
        signal.signal(sig, previous)


def _frame(k: int) -> can.Message:
    return can.Message(arbitration_id=0x100 + k % 16, data=bytes([k % 256] * 8),
                       is_extended_id=False, timestamp=k * 0.002)


@pytest.mark.parametrize("sig", STOP_SIGNALS, ids=lambda s: s.name)
def test_a_stop_signal_sets_the_event_and_the_handlers_come_back(own_handlers, sig) -> None:
    handler, calls = own_handlers
    with process_shell() as (stop, recorder):
        assert recorder is None
        assert not stop.is_set()
        os.kill(os.getpid(), sig)
        assert stop.wait(2.0)
    assert calls == []                       # the shell's handler took it, not the old one
    for s in STOP_SIGNALS:
        assert signal.getsignal(s) is handler


def test_the_given_event_is_the_one_yielded(own_handlers) -> None:
    mine = threading.Event()
    with process_shell(stop=mine) as (stop, _):
        assert stop is mine
        signal.raise_signal(signal.SIGTERM)
    assert mine.is_set()


def test_the_handlers_come_back_before_the_recorder_closes(own_handlers, monkeypatch) -> None:
    handler, _ = own_handlers
    seen: list[object] = []

    class FakeRecorder:
        def stop(self) -> None:
            seen.append(signal.getsignal(signal.SIGTERM))

    opened: list[tuple[object, object]] = []

    def fake_open(path, max_bytes=None):
        opened.append((path, max_bytes))
        return FakeRecorder()

    monkeypatch.setattr("can_protocol.shell.open_recorder", fake_open)
    with pytest.raises(RuntimeError, match="loop failed"):
        with process_shell("run.log", max_bytes=4096) as (_, recorder):
            assert isinstance(recorder, FakeRecorder)
            assert signal.getsignal(signal.SIGTERM) is not handler
            raise RuntimeError("loop failed")
    assert opened == [("run.log", 4096)]
    assert seen == [handler]             # closed once, after the signals were given back


def test_a_recording_is_closed_after_an_error_and_holds_every_frame(
        own_handlers, tmp_path: Path) -> None:
    path = tmp_path / "run.log"
    with pytest.raises(RuntimeError, match="loop failed"):
        with process_shell(path) as (_, recorder):
            assert recorder is not None and not recorder.closed
            for k in range(5):
                recorder.on_message_received(_frame(k))
            raise RuntimeError("loop failed")
    assert recorder.closed
    recorder.on_message_received(_frame(5))
    assert recorder.frames == 5 and recorder.dropped == 1
    assert len(path.read_text().splitlines()) == 5


def test_max_bytes_rotates_the_recording(own_handlers, tmp_path: Path) -> None:
    with process_shell(tmp_path / "run.log", max_bytes=2048) as (_, recorder):
        for k in range(400):
            recorder.on_message_received(_frame(k))
        rotations = recorder.rollover_count
    assert rotations >= 3
    assert len(list(tmp_path.iterdir())) == rotations + 1


def test_off_the_main_thread_no_handler_is_touched(own_handlers) -> None:
    handler, _ = own_handlers
    seen: dict[str, object] = {}

    def body() -> None:
        with process_shell() as (stop, _):
            seen.update({s.name: signal.getsignal(s) for s in STOP_SIGNALS}, stop=stop)

    th = threading.Thread(target=body)
    th.start()
    th.join(5.0)
    assert isinstance(seen.pop("stop"), threading.Event)
    assert seen == {s.name: handler for s in STOP_SIGNALS}


# -- a Ctrl-C during start-up that a finaliser swallows --------------------------------

_SWALLOWED = """
import os, signal, sys
import can_protocol.shell as shell
if sys.argv[1] == "remember":
    shell.remember_interrupts()

class Finalised:
    def __del__(self):
        # the handler runs here, inside the finaliser: Python prints "Exception ignored"
        os.kill(os.getpid(), signal.SIGINT)
        for _ in range(100000):
            pass

obj = Finalised()
del obj
print("went on")
with shell.process_shell() as (stop, _):
    print("stop set", stop.is_set())
"""


@pytest.mark.parametrize("mode, stopped", [("remember", True), ("default", False)])
def test_an_interrupt_swallowed_by_a_finaliser_still_stops_the_shell(mode: str,
                                                                     stopped: bool) -> None:
    proc = subprocess.run([sys.executable, "-c", _SWALLOWED, mode], capture_output=True,
                          text=True, timeout=60)
    assert "Exception ignored" in proc.stderr and "KeyboardInterrupt" in proc.stderr
    assert "went on" in proc.stdout
    # Python's own handler loses it (the loop would run its whole duration); remembered,
    # the shell's stop is set on entry and the loop ends at its first check
    assert f"stop set {stopped}" in proc.stdout, proc.stdout + proc.stderr


_IGNORED = """
import signal
import can_protocol.shell as shell
signal.signal(signal.SIGINT, signal.SIG_IGN)
restore = shell.remember_interrupts()
print(signal.getsignal(signal.SIGINT) is signal.SIG_IGN)
restore()
print(signal.getsignal(signal.SIGINT) is signal.SIG_IGN)
signal.signal(signal.SIGINT, signal.default_int_handler)
restore = shell.remember_interrupts()
print(signal.getsignal(signal.SIGINT) is signal.default_int_handler)
restore()
print(signal.getsignal(signal.SIGINT) is signal.default_int_handler)
"""


def test_remember_interrupts_leaves_another_handler_alone_and_restores_its_own() -> None:
    out = subprocess.run([sys.executable, "-c", _IGNORED], capture_output=True, text=True,
                         check=True, timeout=60).stdout.split()
    assert out == ["True", "True", "False", "True"]
