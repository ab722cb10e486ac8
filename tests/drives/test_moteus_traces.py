"""CAN FD and 29-bit ids end to end with moteus drives: a recorded run in candump
(``##``), ASC and BLF, read back by python-can's readers and the bench's, and replayed
bit-exact into a fresh controller (the moteus command frames compared byte for byte)."""

from __future__ import annotations

import can
import pytest

from can_protocol.recording import open_recorder
from firmware_py.runtime.core import ControllerCore
from hil_bench.cli.replay import drive_frames
from hil_bench.hil.run import run_hil
from hil_bench.trace.readers import read_trace
from hil_bench.trace.replay import replay_into_controller
from tests.drives.helpers import moteus_scenario

SUFFIXES = (".log", ".asc", ".blf")


class _Fan(can.Listener):
    def __init__(self, listeners):
        self.listeners = listeners

    def on_message_received(self, msg):
        for listener in self.listeners:
            listener.on_message_received(msg)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    out = tmp_path_factory.mktemp("moteus")
    paths = [out / f"run{s}" for s in SUFFIXES]
    recorders = [open_recorder(p) for p in paths]
    sc = moteus_scenario()
    try:
        res = run_hil(sc, duration_s=0.4, keep_frames=True, listener=_Fan(recorders))
    finally:
        for r in recorders:
            r.stop()
    assert res.final_state == "running", res.fault_reason
    return sc, res, dict(zip(SUFFIXES, paths, strict=True))


def _key(m: can.Message):
    return (m.arbitration_id, m.is_extended_id, m.is_fd, bool(m.bitrate_switch),
            bytes(m.data))


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_python_can_reads_what_we_write(recorded, suffix):
    _, res, paths = recorded
    want = [_key(m) for m in res.frames]
    got = [_key(m) for m in can.LogReader(paths[suffix]) if not m.is_error_frame]
    assert got == want
    fd = [k for k in want if k[2]]
    assert fd and all(k[1] and k[3] for k in fd)        # FD frames: 29-bit ids, BRS
    if suffix == ".log":
        text = paths[suffix].read_text()
        assert "00008001##1" in text                     # candump's FD format


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_bench_reads_what_we_write(recorded, suffix):
    _, res, paths = recorded
    trace = read_trace(paths[suffix])
    assert not trace.issues
    assert [_key(trace.message(i)) for i in range(len(trace))] == [_key(m) for m in res.frames]


def test_replay_is_bit_exact_and_sees_a_change(recorded):
    sc, _, paths = recorded
    trace = read_trace(paths[".log"])
    core = ControllerCore(sc.controller)
    raw = drive_frames(core)
    assert sorted(f.arbitration_id for f in raw) == [0x8001, 0x8003]
    result = replay_into_controller(trace, core, compare=(), raw_compare=raw)
    assert result.bit_exact, result.first
    assert result.compared > 400
    changed = moteus_scenario({"law": {"gains": {"kw": 4.4}}})
    other = replay_into_controller(trace, ControllerCore(changed.controller), compare=(),
                                   raw_compare=drive_frames(ControllerCore(changed.controller)))
    assert other.mismatched > 0
