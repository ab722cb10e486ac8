"""The live bridge on python-can's virtual bus: a Foxglove WebSocket client on 127.0.0.1
sees the channels the shipped layout names and receives the frames' messages."""

from __future__ import annotations

import json
import struct
import time
import uuid
from typing import Any

import can
import pytest
from websockets.sync.client import connect

from firmware_py.cli import main as firmware_main
from firmware_py.foxglove import topics as tp
from firmware_py.foxglove.bridge import Bridge, parse_address
from hil_bench.foxglove.layout import LAYOUT_PATH, layout_topics
from hil_bench.trace.readers import read_trace

_SUBPROTOCOL = "foxglove.sdk.v1"    # the SDK server's name of the ws-protocol
_MESSAGE_DATA = 0x01


def _advertised(ws: Any, timeout: float = 5.0) -> dict[str, dict]:
    channels: dict[str, dict] = {}
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            raw = ws.recv(timeout=0.5)
        except TimeoutError:
            if channels:
                return channels
            continue
        if isinstance(raw, str):
            msg = json.loads(raw)
            if msg.get("op") == "advertise":
                channels.update({c["topic"]: c for c in msg["channels"]})
        elif channels:
            break
    return channels


def test_a_websocket_client_sees_the_layouts_channels_and_receives_messages(demo_run
                                                                             ) -> None:
    trace = read_trace(demo_run[0] / "trace.log")
    channel = f"bridge-{uuid.uuid4().hex[:8]}"
    bridge = Bridge("127.0.0.1", 0)
    listen = can.Bus(interface="virtual", channel=channel)
    send = can.Bus(interface="virtual", channel=channel)
    notifier = can.Notifier(listen, [bridge], timeout=0.05)
    try:
        with connect(f"ws://127.0.0.1:{bridge.port}", subprotocols=[_SUBPROTOCOL],
                     open_timeout=5) as ws:
            channels = _advertised(ws)
            wanted = layout_topics(json.loads(LAYOUT_PATH.read_text())) - {
                tp.TRUTH, tp.TRACKING, tp.ESTIMATE}
            assert wanted <= set(channels), wanted - set(channels)
            assert channels[tp.LOG]["schemaName"] == "foxglove.Log"
            assert channels[tp.message_topic("TorqueCmd_M0")]["schemaEncoding"] == "jsonschema"
            subs = {1: tp.message_topic("TorqueCmd_M0"), 2: tp.LOG, 3: tp.TF}
            ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                {"id": k, "channelId": channels[t]["id"]} for k, t in subs.items()]}))
            time.sleep(0.3)                 # the server takes the subscription
            message, _ = trace.message_factory()
            n = min(len(trace), 1500)
            for i in range(n):
                send.send(message(i))
            got: dict[int, list[bytes]] = {k: [] for k in subs}
            want_torque = int(sum(1 for i in range(n) if trace.arbitration_id[i] == 0x42))
            end = time.monotonic() + 10.0
            while time.monotonic() < end and len(got[1]) < want_torque:
                try:
                    raw = ws.recv(timeout=1.0)
                except TimeoutError:
                    continue
                if isinstance(raw, bytes) and raw[0] == _MESSAGE_DATA:
                    sub, _stamp = struct.unpack_from("<IQ", raw, 1)
                    got[sub].append(raw[13:])
    finally:
        notifier.stop()
        listen.shutdown()
        send.shutdown()
        bridge.stop()
    assert bridge.frames == n
    assert len(got[1]) == want_torque > 100
    rows = [json.loads(p) for p in got[1]]
    assert {r["integrity"] for r in rows} == {"ok"} and "Torque" in rows[0]
    assert got[2] and got[3]                # logs (state changes) and transforms arrived


def test_parse_address_and_a_bad_address_is_exit_2(capsys) -> None:
    assert parse_address("127.0.0.1:8765") == ("127.0.0.1", 8765)
    assert parse_address(":9000") == ("127.0.0.1", 9000)
    for bad in ("8765", "host:", "host:99999"):
        with pytest.raises(ValueError):
            parse_address(bad)
    assert firmware_main(["bridge", "--foxglove", "nowhere", "--interface", "virtual"]) == 2
    assert "firmware-py bridge: error:" in capsys.readouterr().err


def test_the_console_with_a_bad_foxglove_address_is_exit_2(tmp_path, capsys) -> None:
    trace = tmp_path / "t.log"
    trace.write_text("(0.000000) vcan0 104#7B00000000000000 R\n")
    assert firmware_main(["monitor", "--trace", str(trace), "--foxglove", "nowhere",
                          "--nice", "0"]) == 2      # the test process keeps its priority
    assert "firmware-py monitor: error: --foxglove:" in capsys.readouterr().err
