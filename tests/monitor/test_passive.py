"""The console only listens: a lock-step run gives bit-identical frames with and without
it attached to the bus, and the console saw every frame."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from monitor_runs import digest, run  # noqa: E402


@pytest.mark.slow
def test_lockstep_frames_are_the_same_with_the_console_attached() -> None:
    bare, _ = run(1.0, monitor=False)
    watched, model = run(1.0, monitor=True)
    assert len(bare.frames) > 3000
    assert digest(watched.frames) == digest(bare.frames)
    assert model.frames == len(watched.frames)
