"""Replay into a controller core: bit-exact for lock-step runs, first divergence otherwise."""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

import can
import pytest

from firmware_py.config.typed import ConfigError
from hil_bench.trace.controller import apply_override, load_core_factory
from hil_bench.trace.decode import load_dbc
from hil_bench.trace.frames import Trace
from hil_bench.trace.readers import read_trace
from hil_bench.trace.replay import replay_into_controller
from hil_bench.trace.replay_report import format_replay

DB = load_dbc()
TORQUE_IDS = {DB.get_message_by_name(n).frame_id: n for n in ("TorqueCmd_M0", "TorqueCmd_M1")}


@pytest.fixture(autouse=True)
def _quiet_faults(caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.CRITICAL, logger="firmware_py")


# --- against the runtime's ControllerCore, on a recorded lock-step HIL run -----------------

def test_lockstep_run_replays_bit_exact(lockstep_trace: tuple[Path, Path]) -> None:
    trace_path, scenario = lockstep_trace
    trace = read_trace(trace_path)
    assert not trace.issues
    result = replay_into_controller(trace, load_core_factory(scenario)(), db=DB)
    assert result.mode == "lockstep"
    recorded_torques = sum(int(a) in TORQUE_IDS for a in trace.arbitration_id)
    assert result.compared == recorded_torques > 1000
    assert result.bit_exact, format_replay(result)
    steps = sum(int(a) == DB.get_message_by_name("Step").frame_id for a in trace.arbitration_id)
    assert result.first is None and result.ticks == steps > 600
    running = [i for i in range(len(trace)) if int(trace.arbitration_id[i]) in TORQUE_IDS
               and trace.payload(i)[1] >> 4 == 1]  # Mode = TORQUE: the law was in charge
    assert len(running) > 1000


def test_changed_gain_names_the_first_differing_frame(lockstep_trace: tuple[Path, Path]) -> None:
    trace_path, scenario = lockstep_trace
    trace = read_trace(trace_path)
    factory = load_core_factory(scenario, ["law.gains.kw=4.5"])
    assert factory().config.law.gains.kw == 4.5
    produced: list[can.Message] = []
    result = replay_into_controller(
        trace, factory(), db=DB,
        on_tick=lambda now, frames: produced.extend(
            f for f in frames if f.arbitration_id in TORQUE_IDS))
    assert not result.bit_exact and result.mismatched > 0
    # The first difference found independently: recorded and produced torques side by side.
    recorded = [i for i in range(len(trace)) if int(trace.arbitration_id[i]) in TORQUE_IDS]
    assert len(recorded) == len(produced)
    first = next(k for k, (i, m) in enumerate(zip(recorded, produced, strict=True))
                 if trace.payload(i) != bytes(m.data))
    d = result.first
    assert d is not None
    assert d.trace_index == recorded[first]
    assert d.message == TORQUE_IDS[int(trace.arbitration_id[recorded[first]])]
    assert d.matched_before == first
    assert d.recorded.data_hex == trace.payload(recorded[first]).hex().upper()
    assert d.produced is not None
    assert d.produced.data_hex == bytes(produced[first].data).hex().upper()
    assert d.recorded.signals["Torque"] != d.produced.signals["Torque"]
    assert d.state == "running" and d.step_index is not None
    assert d.tick_time_s == pytest.approx(d.step_index * 0.002)
    report = format_replay(result)
    assert f"frame {d.message} #{d.ordinal} (trace row {d.trace_index})" in report
    assert "DIVERGED" in report


def test_unknown_override_is_a_clear_error(lockstep_trace: tuple[Path, Path]) -> None:
    _, scenario = lockstep_trace
    with pytest.raises(ConfigError, match=r"with --set law.gains.kx=1\): law.gains.kx: "
                                          r"unknown key"):
        load_core_factory(scenario, ["law.gains.kx=1"])


# --- the replay machinery against the minimal contract (a toy core) ------------------------

class ToyCore:
    """Minimal core: torque = gain * last encoder angle, sent on every tick."""

    def __init__(self, gain: float, stop_after: int | None = None) -> None:
        self.gain = gain
        self.angle = 0.0
        self.state = "running"
        self.fault_reason: str | None = None
        self.handled: list[tuple[int, float]] = []
        self.ticks = 0
        self.stop_after = stop_after

    def handle(self, msg: can.Message, now: float) -> None:
        self.handled.append((msg.arbitration_id, now))
        if msg.arbitration_id == 0x0C2:
            self.angle = DB.decode_message(0x0C2, bytes(msg.data))["Angle"]

    def tick(self, now: float) -> list[can.Message]:
        self.ticks += 1
        if self.stop_after is not None and self.ticks > self.stop_after:
            self.state, self.fault_reason = "fault", "toy"
            return []
        torque = round(self.gain * self.angle, 3)
        data = DB.encode_message("TorqueCmd_M0", {"E2E_CRC": 0, "E2E_Counter": self.ticks % 16,
                                                  "Mode": 1, "Torque": torque})
        return [can.Message(arbitration_id=0x042, is_extended_id=False, data=data,
                            timestamp=now)]


def _toy_trace(gain: float, steps: int = 20, lockstep: bool = True) -> Trace:
    core = ToyCore(gain)
    frames: list[can.Message] = []
    for k in range(steps):
        t = 100.0 + 0.002 * k
        enc = can.Message(arbitration_id=0x0C2, is_extended_id=False, timestamp=t,
                          data=DB.encode_message("Encoder_M0", {
                              "E2E_CRC": 0, "E2E_Counter": k % 16, "Angle": 0.01 * k,
                              "Velocity": 0.0}))
        frames.append(enc)
        core.handle(enc, t)
        if lockstep:
            frames.append(can.Message(arbitration_id=0x1C5, is_extended_id=False, timestamp=t,
                                      data=DB.encode_message("Step", {
                                          "E2E_CRC": 0, "E2E_Counter": k % 16, "StepIndex": k,
                                          "VirtualTime": 2000 * k})))
        for out in core.tick(t):
            out.timestamp = t + 0.0003
            out.is_rx = False
            frames.append(out)
    return Trace.from_messages(frames)


@pytest.mark.parametrize("lockstep", [True, False], ids=["lockstep", "realtime"])
def test_toy_core_same_gain_is_bit_exact_other_gain_diverges(lockstep: bool) -> None:
    trace = _toy_trace(2.0, lockstep=lockstep)
    same = replay_into_controller(trace, ToyCore(2.0), db=DB, compare=["TorqueCmd_M0"])
    assert same.mode == ("lockstep" if lockstep else "realtime")
    assert same.bit_exact and same.compared == 20
    other = replay_into_controller(trace, ToyCore(2.5), db=DB, compare=["TorqueCmd_M0"])
    assert not other.bit_exact
    # torque 0.0 at k = 0 and 1 for both gains?  k=0: 0 = 0; k=1: 0.02 vs 0.025 -> ordinal 1.
    assert other.first is not None and other.first.ordinal == 1
    assert other.first.recorded.signals["Torque"] == pytest.approx(0.02)
    assert other.first.produced is not None
    assert other.first.produced.signals["Torque"] == pytest.approx(0.025)
    assert other.mismatched == 19 and other.max_abs_diff["TorqueCmd_M0.Torque"] == pytest.approx(
        0.095)


def test_lockstep_inputs_are_handled_at_the_step_virtual_time() -> None:
    trace = _toy_trace(1.0, steps=3)
    core = ToyCore(1.0)
    replay_into_controller(trace, core, db=DB, compare=["TorqueCmd_M0"])
    assert core.handled == [(0x0C2, 0.0), (0x1C5, 0.0), (0x0C2, 0.002), (0x1C5, 0.002),
                            (0x0C2, 0.004), (0x1C5, 0.004)]


def test_a_core_that_stops_sending_reports_missing_frames() -> None:
    trace = _toy_trace(1.0, steps=10)
    result = replay_into_controller(trace, ToyCore(1.0, stop_after=6), db=DB,
                                    compare=["TorqueCmd_M0"])
    assert (result.compared, result.matched, result.missing) == (6, 6, 4)
    assert result.first is not None and result.first.produced is None
    assert result.first.ordinal == 6 and result.first.state == "fault"
    assert "(nothing sent)" in format_replay(result)


def test_compare_e2e_off_ignores_counters_only() -> None:
    trace = _toy_trace(1.0, steps=5)
    shifted = ToyCore(1.0)
    shifted.ticks = 3  # counters start elsewhere, as in a recording begun mid-run
    assert not replay_into_controller(trace, shifted, db=DB, compare=["TorqueCmd_M0"]).bit_exact
    shifted = ToyCore(1.0)
    shifted.ticks = 3
    assert replay_into_controller(trace, shifted, db=DB, compare=["TorqueCmd_M0"],
                                  compare_e2e=False).bit_exact


def test_apply_override_on_frozen_dataclasses() -> None:
    @dataclasses.dataclass(frozen=True)
    class Inner:
        k: float = 1.0
        v: tuple[int, ...] = (1, 2)

    @dataclasses.dataclass(frozen=True)
    class Outer:
        inner: Inner = Inner()

    cfg = apply_override(Outer(), "inner.k", 3)
    assert cfg.inner.k == 3.0 and isinstance(cfg.inner.k, float)
    assert apply_override(cfg, "inner.v", [4]).inner.v == (4,)
    with pytest.raises(KeyError, match="no field 'x'"):
        apply_override(cfg, "inner.x", 1)


def test_frames_of_the_last_tick_cut_by_the_end_of_the_recording_are_not_extra() -> None:
    full = _toy_trace(1.0, steps=5)
    cut = Trace.from_messages(list(full.messages())[:-1])  # stop after the last step frame
    result = replay_into_controller(cut, ToyCore(1.0), db=DB, compare=["TorqueCmd_M0"])
    assert (result.compared, result.extra, result.cut_at_end) == (4, 0, 1)
    assert result.bit_exact
    assert "(+1 after the end of the recording)" in format_replay(result)
