"""The real-time demo's bus served live (``hil-bench demo --realtime --foxglove``): a
WebSocket client on 127.0.0.1 subscribed to a torque channel receives its messages
while the run lasts, and the run's torque commands are the same in number and interval
as in the same run without the server."""

from __future__ import annotations

import json
import os
import struct
import threading
import time
from typing import Any

import can
import numpy as np
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

import can_protocol as cp
from firmware_py.foxglove import topics as tp
from hil_bench.cli import main as cli_main
from hil_bench.foxglove.live import Tee, start_live
from hil_bench.hil.run import run_hil
from hil_bench.hil.setup import scenario_with

_SUBPROTOCOL = "foxglove.sdk.v1"
_MESSAGE_DATA = 0x01
_TORQUE = tp.message_topic("TorqueCmd_M0")
DURATION_S = 2.5


class _Frames(can.Listener):
    """The torque command stamps of motor 0 as the run's tap hands them over."""

    def __init__(self, fid: int) -> None:
        self.fid, self.t = fid, []

    def on_message_received(self, msg: can.Message) -> None:
        if msg.arbitration_id == self.fid:
            self.t.append(msg.timestamp)


def _client(port: int, subscribed: threading.Event, stop: threading.Event,
            got: list[bytes]) -> None:
    with connect(f"ws://127.0.0.1:{port}", subprotocols=[_SUBPROTOCOL], open_timeout=10,
                 max_size=None) as ws:
        channels: dict[str, int] = {}
        while _TORQUE not in channels:
            raw = ws.recv(timeout=10)
            if isinstance(raw, str) and json.loads(raw).get("op") == "advertise":
                channels.update({c["topic"]: c["id"] for c in json.loads(raw)["channels"]})
        ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": 1, "channelId": channels[_TORQUE]}]}))
        subscribed.set()
        while not stop.is_set():
            try:
                raw = ws.recv(timeout=0.2)
            except TimeoutError:
                continue
            except ConnectionClosed:
                return                  # the server stopped first
            if isinstance(raw, bytes) and raw[0] == _MESSAGE_DATA:
                assert struct.unpack_from("<I", raw, 1)[0] == 1
                got.append(raw[13:])


def _intervals(t: list[float]) -> tuple[int, float, float]:
    d = np.diff(np.asarray(t))
    return len(t), float(np.median(d)), float(np.percentile(d, 99))


def _run(scenario: Any, fid: int, live: Any = None) -> _Frames:
    frames = _Frames(fid)
    run_hil(scenario, duration_s=DURATION_S, realtime=True, noise=False,
            listener=frames if live is None else Tee(frames, live))
    return frames


def test_a_live_client_receives_torques_and_the_run_keeps_its_rate() -> None:
    scenario = scenario_with({})
    bus = scenario.controller.bus or cp.BusConfig()
    fid = next(fid for f, n, fid in cp.id_table(bus)
               if f is cp.Function.TORQUE_CMD and n == bus.motors[0])
    _run(scenario, fid)                 # warm-up: kernels and caches of both loops
    off = _run(scenario, fid)
    live = start_live("127.0.0.1:0", scenario)
    subscribed, stop, got = threading.Event(), threading.Event(), []
    client = threading.Thread(target=_client, args=(live.port, subscribed, stop, got))
    client.start()
    assert subscribed.wait(20), "the client did not subscribe"
    time.sleep(0.3)                     # the server takes the subscription
    try:
        on = _run(scenario, fid, live)
    finally:
        live.stop()
        time.sleep(0.5)                 # the client drains what is on its way
        stop.set()
        client.join(10)
    n_off, med_off, p99_off = _intervals(off.t)
    n_on, med_on, p99_on = _intervals(on.t)
    print(f"\ntorque commands off: {n_off}, median {med_off * 1e3:.3f} ms, p99 "
          f"{p99_off * 1e3:.3f} ms\ntorque commands on: {n_on}, median {med_on * 1e3:.3f} ms, "
          f"p99 {p99_on * 1e3:.3f} ms; served {live.frames} frames, dropped {live.dropped}, "
          f"client received {len(got)} torque messages; load {os.getloadavg()[0]:.1f}")
    # the client got the torque channel's messages, the run's own commands
    rows = [json.loads(p) for p in got]
    assert len(rows) >= 0.9 * n_on and {r["integrity"] for r in rows} == {"ok"}
    assert all("Torque" in r for r in rows)
    assert live.dropped == 0 and live.frames == live.queued
    # the loop's commands unchanged: as many (the run's length is plant time), at the
    # same period; a loaded 2-core machine makes the tails noisy, so the medians are
    # held to a quarter of the period and the tail to a loose bound
    assert abs(n_on - n_off) <= 0.05 * n_off
    assert abs(med_on - med_off) <= 0.25 * med_off
    assert p99_on <= max(3.0 * p99_off, p99_off + 0.02)


def test_foxglove_without_realtime_is_exit_2(tmp_path, capsys) -> None:
    assert cli_main.main(["demo", "--out", str(tmp_path / "d"), "--foxglove",
                          "127.0.0.1:0", "--duration", "0.1"]) == 2
    assert "--realtime" in capsys.readouterr().err
