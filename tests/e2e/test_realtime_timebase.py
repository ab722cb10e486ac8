"""A real-time recording holds both directions in one wall-clock time base.

Controller and emulator processes' shells (``run_controller`` / ``run_emulator``, real
time) in two threads on python-can's virtual bus, whose receive stamps are
``time.time()`` as the kernel's SocketCAN stamps are; the SocketCAN run is in
``tests/vm`` (``test_runtime_socketcan.py``).
"""

from __future__ import annotations

import threading
import time

import can

from can_protocol.timebase import WallClockRecording
from firmware_py.runtime.bus import make_bus
from firmware_py.runtime.process import run_controller
from hil_bench.hil.emulate import run_emulator
from hil_bench.hil.setup import scenario_with
from hil_bench.trace.readers import read_trace
from hil_bench.trace.timing import command_timing


def test_own_frames_are_restamped_and_merged_in_time_order() -> None:
    written: list[can.Message] = []

    class Sink(can.Listener):
        def on_message_received(self, msg: can.Message) -> None:
            written.append(msg)

    now = [100.0]
    rec = WallClockRecording(Sink(), clock=lambda: now[0])
    own = can.Message(timestamp=0.002, arbitration_id=0x41, is_rx=False)
    rec.on_message_received(own)                       # sent at wall time 100.0
    assert own.timestamp == 0.002                      # the caller's frame is untouched
    # read after the send, received before it: written first
    rec.on_message_received(can.Message(timestamp=99.9995, arbitration_id=0xC2))
    rec.on_message_received(can.Message(timestamp=100.0004, arbitration_id=0xC3))
    now[0] = 100.0020
    rec.on_message_received(can.Message(timestamp=0.004, arbitration_id=0x41, is_rx=False))
    rec.flush()
    assert [m.arbitration_id for m in written] == [0xC2, 0x41, 0xC3, 0x41]
    assert [m.timestamp for m in written] == [99.9995, 100.0, 100.0004, 100.002]
    assert [m.is_rx for m in written] == [True, False, True, False]


def test_realtime_processes_record_both_directions_on_the_wall_clock(tmp_path) -> None:
    # loose thresholds: this test is about stamps, not about how a loaded machine
    # schedules two threads; 100 Hz and a 500 Hz plant keep the two loops within what
    # one interpreter on a busy machine sustains
    scenario = scenario_with({"runtime": {"timing": "realtime", "rate_hz": 100.0,
                                          "stale_periods": 200, "overrun_limit": 100000,
                                          "e2e_reject_limit": 1000, "estimator": "passthrough"},
                              "imu": {"rate_hz": 100.0}, "encoders": {"rate_hz": 100.0},
                              "sim": {"plant_hz": 500.0}})
    ctl_log, emu_log = tmp_path / "ctl.log", tmp_path / "emu.log"
    chan = f"timebase-{id(tmp_path)}"
    stop_emu = threading.Event()
    errors: list[BaseException] = []

    def emulator() -> None:
        try:
            with make_bus("virtual", chan) as bus:
                run_emulator(scenario, bus, lockstep=False, record=emu_log, stop=stop_emu,
                             duration_s=60.0)
        except BaseException as exc:  # noqa: BLE001 - reported by the test
            errors.append(exc)

    emu = threading.Thread(target=emulator, daemon=True)
    wall_start = time.time()
    with make_bus("virtual", chan) as sniffer:
        emu.start()
        # the controller's loop starts once the emulator streams (its kernels are built)
        first = sniffer.recv(timeout=600.0)
    assert first is not None, "the emulator sent nothing"
    with make_bus("virtual", chan) as bus:
        run_controller(scenario, bus, lockstep=False, record=ctl_log, duration_s=1.5)
    stop_emu.set()
    emu.join(timeout=60)
    wall_end = time.time()
    assert not errors, errors
    ctl = command_timing(read_trace(ctl_log), scenario.bus)
    emu_t = command_timing(read_trace(emu_log), scenario.bus)
    print(f"\ncontroller trace: {ctl.as_dict()}\nemulator trace: {emu_t.as_dict()}")
    for timing in (ctl, emu_t):
        assert timing.sent > 50 and timing.received > 50       # both directions
        assert timing.backwards == 0                             # one monotone base
        assert wall_start <= timing.first <= timing.last <= wall_end   # the wall clock
    # every torque command after the sensor frame before it. Two loops sharing one
    # interpreter on a loaded machine read frames late (hundreds of ms when overloaded),
    # so the latency bound is checked on SocketCAN with two processes (tests/vm); here
    # only that the order is right
    assert ctl.delays_s.size > 50
    assert ctl.delays_s.min() >= 0.0      # (microsecond stamps: 0 is one microsecond)
    assert ctl.delays_s.max() < 1.0


def test_in_process_realtime_run_keeps_both_directions_on_the_wall_clock() -> None:
    """``run_hil(realtime=True)`` (``hil-bench demo --realtime``): the frames the emulator
    sent (its loop's seconds) and received (the bus's wall clock) in one base, in order."""
    from hil_bench.hil.run import run_hil

    before = time.time()
    res = run_hil(scenario_with({}), duration_s=0.3, realtime=True, keep_frames=True)
    after = time.time()
    stamps = [m.timestamp for m in res.frames]
    assert {m.is_rx for m in res.frames} == {True, False}, "both directions kept"
    assert before <= min(stamps) and max(stamps) <= after
    assert all(b >= a for a, b in zip(stamps, stamps[1:], strict=False)), "in time order"
