"""CPU cost of the live Foxglove bridge per frame, with a client subscribed to every
channel (JSON lines on stdout).

A lock-step run of ``--seconds`` (500 Hz, the whole contract) is fed frame by frame into
:class:`firmware_py.foxglove.bridge.Bridge` (what its notifier thread does with each
received frame: convert, hand to the SDK's server), while a WebSocket client on
127.0.0.1 subscribed to every advertised channel drains what the server sends.
``cpu_us_per_frame`` is the feeding thread's CPU time (``time.thread_time``) per frame;
``cpu_share_at_bus_rate`` that times the run's own frame rate: the share of one core
the bridge's conversion takes on a live 500 Hz bus (the server's own threads, in Rust,
not counted). ``--repeat`` rounds.

Run: ``python benchmarks/bench_foxglove_bridge.py [--seconds 4] [--repeat 3]``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import threading
import time
from pathlib import Path

from websockets.sync.client import connect

from can_protocol.recording import open_recorder
from firmware_py.foxglove.bridge import Bridge
from hil_bench.trace.readers import read_trace


def _record(path: Path, seconds: float) -> None:
    from hil_bench.hil.run import run_hil
    from hil_bench.scenario import load_scenario, scenario_path

    with open_recorder(path) as recorder:
        run_hil(load_scenario(scenario_path("ball_robot")), duration_s=seconds, noise=False,
                listener=recorder)


def _client(port: int, ready: threading.Event, stop: threading.Event, counts: list[int]
            ) -> None:
    with connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"],
                 open_timeout=5, max_size=None) as ws:
        channels: list[int] = []
        while not channels:
            msg = ws.recv(timeout=5)
            if isinstance(msg, str) and json.loads(msg).get("op") == "advertise":
                channels = [c["id"] for c in json.loads(msg)["channels"]]
        ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": k, "channelId": c} for k, c in enumerate(channels)]}))
        time.sleep(0.3)
        ready.set()
        while not stop.is_set():
            try:
                msg = ws.recv(timeout=0.2)
            except TimeoutError:
                continue
            if isinstance(msg, bytes):
                counts[0] += 1


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "run.log"
        _record(path, args.seconds)
        trace = read_trace(path)
        message, _ = trace.message_factory()
        frames = [message(i) for i in range(len(trace))]
    rate = len(frames) / float(trace.t[-1] - trace.t[0])
    for k in range(args.repeat):
        bridge = Bridge("127.0.0.1", 0)
        ready, stop, counts = threading.Event(), threading.Event(), [0]
        th = threading.Thread(target=_client, args=(bridge.port, ready, stop, counts))
        th.start()
        ready.wait(10)
        c0, w0 = time.thread_time(), time.perf_counter()
        for msg in frames:
            bridge.on_message_received(msg)
        cpu, wall = time.thread_time() - c0, time.perf_counter() - w0
        time.sleep(1.0)                 # the client drains what is queued
        stop.set()
        th.join()
        bridge.stop()
        per = cpu / len(frames)
        print(json.dumps({"name": "bridge_cpu", "round": k, "frames": len(frames),
                          "bus_frames_per_s": rate, "cpu_us_per_frame": per * 1e6,
                          "wall_us_per_frame": wall / len(frames) * 1e6,
                          "cpu_share_at_bus_rate": per * rate,
                          "messages_received": counts[0]}), flush=True)


if __name__ == "__main__":
    main()
