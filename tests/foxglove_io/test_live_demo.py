"""The real-time demo's bus served live (``hil-bench demo --realtime --foxglove``): a
WebSocket client on 127.0.0.1 subscribed to a torque channel receives its messages
while the run lasts, and the run's torque commands are the same in number and interval
as in the same run without the server."""

from __future__ import annotations

import json
import multiprocessing
import os
import time
from typing import Any

import can
import numpy as np
import pytest

import can_protocol as cp
from hil_bench.cli import main as cli_main
from hil_bench.foxglove.live import Tee, start_live
from hil_bench.hil.run import run_hil
from hil_bench.hil.setup import scenario_with
from tests.foxglove_io.helpers import ws_torque_client

DURATION_S = 2.5


class _Frames(can.Listener):
    """The torque command stamps of motor 0 as the run's tap hands them over."""

    def __init__(self, fid: int) -> None:
        self.fid, self.t = fid, []

    def on_message_received(self, msg: can.Message) -> None:
        if msg.arbitration_id == self.fid:
            self.t.append(msg.timestamp)


def _intervals(t: list[float]) -> tuple[int, float, float]:
    d = np.diff(np.asarray(t))
    return len(t), float(np.median(d)), float(np.percentile(d, 99))


def _run(scenario: Any, fid: int, live: Any = None) -> _Frames:
    frames = _Frames(fid)
    run_hil(scenario, duration_s=DURATION_S, realtime=True, noise=False,
            listener=frames if live is None else Tee(frames, live))
    return frames


@pytest.mark.slow
def test_a_live_client_receives_torques_and_the_run_keeps_its_rate() -> None:
    # the loops at the demo's 500 Hz; the fault limits relaxed as the other real-time
    # tests relax them, so that a loaded machine does not stop a run with a stale sensor
    scenario = scenario_with({"runtime": {"stale_periods": 200, "overrun_limit": 100000,
                                          "e2e_reject_limit": 1000}})
    bus = scenario.controller.bus or cp.BusConfig()
    fid = next(fid for f, n, fid in cp.id_table(bus)
               if f is cp.Function.TORQUE_CMD and n == bus.motors[0])
    warm = _run(scenario, fid)          # warm-up (caches of both loops), and a first
    off = _run(scenario, fid)           # measure of how much two runs differ anyway
    live = start_live("127.0.0.1:0", scenario)
    ctx = multiprocessing.get_context("spawn")
    answers, child_end = ctx.Pipe()
    client = ctx.Process(target=ws_torque_client, args=(live.port, child_end), daemon=True)
    client.start()
    try:
        assert answers.poll(60) and answers.recv() == "subscribed"
        time.sleep(0.3)                 # the server takes the subscription
        on = _run(scenario, fid, live)
    finally:
        live.stop()                     # the client's connection closes with the server
    assert answers.poll(30), "the client did not report"
    got = answers.recv()
    client.join(10)
    n_off, med_off, p99_off = _intervals(off.t)
    n_on, med_on, p99_on = _intervals(on.t)
    noise = abs(len(warm.t) - n_off)
    print(f"\ntorque commands warm-up: {len(warm.t)}; off: {n_off}, median "
          f"{med_off * 1e3:.3f} ms, p99 {p99_off * 1e3:.3f} ms\ntorque commands on: {n_on}, "
          f"median {med_on * 1e3:.3f} ms, "
          f"p99 {p99_on * 1e3:.3f} ms; served {live.frames} frames, dropped {live.dropped}, "
          f"client received {len(got)} torque messages; load {os.getloadavg()[0]:.1f}")
    # the client got the torque channel's messages, the run's own commands
    rows = [json.loads(p) for p in got]
    assert len(rows) >= 0.9 * n_on and {r["integrity"] for r in rows} == {"ok"}
    assert all("Torque" in r for r in rows)
    assert live.dropped == 0 and live.frames == live.sent and live.port > 0
    # the loop's commands unchanged: as many (the run's length is plant time), at the
    # same period. On a loaded 2-core machine a run without the server already misses
    # periods: the count is held to 10 % or twice what the two runs without the server
    # differ by, the medians to a quarter of the period and the tail to a loose bound
    assert abs(n_on - n_off) <= max(0.10 * n_off, 2 * noise)
    assert abs(med_on - med_off) <= 0.25 * med_off
    assert p99_on <= max(3.0 * p99_off, p99_off + 0.02)


def test_foxglove_without_realtime_is_exit_2(tmp_path, capsys) -> None:
    assert cli_main.main(["demo", "--out", str(tmp_path / "d"), "--foxglove",
                          "127.0.0.1:0", "--duration", "0.1"]) == 2
    assert "--realtime" in capsys.readouterr().err
