"""The emulator's real-time loop on a computer too slow for its tick: it still reads the
controller's frames (and so arms a READY controller), and the plant still advances."""

from __future__ import annotations

import time
import uuid

import can

import can_protocol as cp
from hil_bench.emulator.core import EmulatorCore
from hil_bench.emulator.lockstep import run_emulator_realtime
from hil_bench.hil.setup import default_scenario, initial_state

BUS = cp.BusConfig()
ARM_IDS = {cp.frame_id(BUS, f, n) for f, n, _ in cp.id_table(BUS) if f == cp.Function.ARM_CMD}


def test_a_late_realtime_loop_still_hears_the_controller_and_arms_it() -> None:
    scenario = default_scenario()
    emu = EmulatorCore(scenario, y0=initial_state(scenario), noise=False)
    channel = f"rt-late-{uuid.uuid4().hex[:8]}"
    with can.Bus(interface="virtual", channel=channel) as emu_bus, \
            can.Bus(interface="virtual", channel=channel) as ctrl_bus:
        ctrl_bus.send(cp.Sender(BUS, BUS.controller).controller_status(
            cp.ControllerState.READY, cp.FaultReason.NONE))
        ticks = [0.0]

        def clock() -> float:   # every reading 10 ms later: always behind a 0.5 ms tick
            ticks[0] += 0.01
            return ticks[0]

        run_emulator_realtime(emu, emu_bus, 0.5, tick_s=5e-4, clock=clock)
        sent = []
        while (msg := ctrl_bus.recv(timeout=0)) is not None:
            sent.append(msg)
    assert emu.controller_state == cp.ControllerState.READY
    assert any(m.arbitration_id in ARM_IDS for m in sent)
    assert emu.t > 0.4                     # the plant kept advancing while late


def test_a_realtime_emulator_whose_controller_never_arms_stops_on_its_own(capsys) -> None:
    # a controller that stays READY-less (nobody on the bus): the emulator gives up after
    # --startup-timeout and says so with exit code 1, instead of streaming forever
    from hil_bench.cli import main as bench_cli
    from hil_bench.scenario import scenario_path
    channel = f"rt-noarm-{uuid.uuid4().hex[:8]}"
    with can.Bus(interface="virtual", channel=channel) as ctrl_bus:
        ctrl_bus.send(cp.Sender(BUS, BUS.controller).controller_status(
            cp.ControllerState.WAITING_FOR_SENSORS, cp.FaultReason.NONE))
        t0 = time.monotonic()
        rc = bench_cli.main(["emulate", "--config", str(scenario_path("hil_demo")),
                             "--interface", "virtual", "--channel", channel, "--realtime",
                             "--duration", "1.0", "--startup-timeout", "0.5"])
        wall = time.monotonic() - t0
        heard = 0
        while ctrl_bus.recv(timeout=0) is not None:
            heard += 1
    err = capsys.readouterr().err
    assert rc == 1 and "never released" in err
    assert heard > 10          # it did stream its sensors while it waited
    assert wall < 30.0         # the emulator's start-up plus 0.5 s, not forever
