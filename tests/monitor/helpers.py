"""Shared pieces of the console's tests: the screen as text, a recorded run."""

from __future__ import annotations

from pathlib import Path

import can
from rich.console import Console
from textual.widgets import Label, Static

from hil_bench.emulator.config import FaultEvent, FaultsConfig
from hil_bench.hil.run import run_hil
from hil_bench.hil.setup import default_scenario

#: per fault kind of the emulator's list: the stream it acts on (as tests/e2e/test_faults)
FAULT_TARGETS = {"drop_stream": "imu", "corrupt_crc": "imu", "freeze_counter": "encoder",
                 "drop_frames": "imu", "delay_frames": "imu", "nan_value": "imu",
                 "out_of_range": "encoder", "stop_answering": "all"}
ONSET = 0.5


def screen_text(app) -> str:
    """The text of every Static and Label of the console, as the terminal shows it."""
    console = Console(width=200, record=True, file=open("/dev/null", "w"))  # noqa: SIM115
    parts = []
    for w in app.query(Static):
        content = w.content
        if isinstance(w, Label) or isinstance(content, str):
            parts.append(str(content))
        else:
            console.print(content)
            parts.append(console.export_text(clear=True))
    return "\n".join(parts)


def fault_run(kind: str, listener: can.Listener | None = None, channel: str | None = None,
              keep_frames: bool = False):
    """A lock-step HIL run of the demo scenario with ``kind`` injected at ONSET."""
    faults = FaultsConfig(events=(FaultEvent(kind=kind, target=FAULT_TARGETS[kind],
                                             start_s=ONSET),), seed=3)
    return run_hil(default_scenario(), duration_s=ONSET + 0.1, noise=True, faults=faults,
                   listener=listener, channel=channel, keep_frames=keep_frames)


def record(frames: list[can.Message], path: Path) -> Path:
    """Write frames to a python-can log file (the format by suffix)."""
    with can.Logger(str(path)) as log:
        for m in frames:
            log.on_message_received(m)
    return path
