"""Reading exported MCAP files back with the ``mcap`` package (and its protobuf decoder
for Foxglove's well-known messages)."""

from __future__ import annotations

import json
import os
import struct
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.decoder import DecoderFactory as McapDecoderFactory
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect


class JsonDecoderFactory(McapDecoderFactory):
    """JSON-encoded messages as Python objects."""

    def decoder_for(self, message_encoding: str, schema: Any) -> Any:
        return json.loads if message_encoding == "json" else None


@dataclass
class Channel:
    topic: str
    schema_name: str
    schema_encoding: str
    schema: Any                    # the JSON schema (dict) or the protobuf descriptor bytes
    log_times: list[int] = field(default_factory=list)
    messages: list[Any] = field(default_factory=list)   # dicts, or decoded protobuf


def read_mcap(path: Path) -> dict[str, Channel]:
    """Every channel of the file with its messages in the file's log-time order; JSON
    payloads as dicts, protobuf ones decoded through the schema the file carries."""
    channels: dict[str, Channel] = {}
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[JsonDecoderFactory(), DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages(
                log_time_order=True):
            ch = channels.get(channel.topic)
            if ch is None:
                data = (json.loads(schema.data) if schema.encoding == "jsonschema"
                        else schema.data)
                ch = channels[channel.topic] = Channel(channel.topic, schema.name,
                                                       schema.encoding, data)
            ch.log_times.append(message.log_time)
            ch.messages.append(decoded)
    return channels


def file_order_log_times(path: Path) -> dict[str, list[int]]:
    """Log times per topic in the order the messages are stored (not sorted)."""
    out: dict[str, list[int]] = defaultdict(list)
    with path.open("rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            out[channel.topic].append(message.log_time)
    return dict(out)


_PROTOBUF = DecoderFactory()
_DECODERS: dict[str, Any] = {}


def decode_well_known(message: Any, schema_name: str) -> Any:
    """A well-known message of the conversion (a foxglove-sdk message object, opaque in
    Python, or its encoding) decoded as the protobuf message of the SDK's schema
    ``schema_name``, as a reader of the file would see it."""
    import foxglove.messages as fm

    schema = getattr(fm, schema_name.split(".")[1]).get_schema()
    decoder = _DECODERS.get(schema.name)
    if decoder is None:
        from mcap.records import Schema

        # the factory keeps its message classes by schema id: one id per schema
        record = Schema(id=len(_DECODERS) + 1, name=schema.name, encoding=schema.encoding,
                        data=bytes(schema.data))
        decoder = _DECODERS[schema.name] = _PROTOBUF.decoder_for("protobuf", record)
    return decoder(message if isinstance(message, bytes) else message.encode())


_SUBPROTOCOL = "foxglove.sdk.v1"    # the SDK server's name of the ws-protocol
_MESSAGE_DATA = 0x01
_TORQUE = "/can/TorqueCmd_M0"


def ws_torque_client(port: int, answers: Any) -> None:
    """A Foxglove WebSocket client on 127.0.0.1 in a process of its own (its work must not
    take a real-time run's interpreter lock): ``/can/TorqueCmd_M0`` subscribed,
    "subscribed" and then, once the server closes, the messages' payloads sent back
    through ``answers`` (a multiprocessing connection)."""
    os.nice(19)         # it stands for the laptop: the run keeps the machine's CPU
    got: list[bytes] = []
    with connect(f"ws://127.0.0.1:{port}", subprotocols=[_SUBPROTOCOL], open_timeout=20,
                 max_size=None) as ws:
        channels: dict[str, int] = {}
        while _TORQUE not in channels:
            raw = ws.recv(timeout=20)
            if isinstance(raw, str) and json.loads(raw).get("op") == "advertise":
                channels.update({c["topic"]: c["id"] for c in json.loads(raw)["channels"]})
        ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": 1, "channelId": channels[_TORQUE]}]}))
        answers.send("subscribed")
        while True:
            try:
                raw = ws.recv(timeout=60)
            except (TimeoutError, ConnectionClosed):
                break                   # the server stopped
            if isinstance(raw, bytes) and raw[0] == _MESSAGE_DATA:
                assert struct.unpack_from("<I", raw, 1)[0] == 1
                got.append(raw[13:])
    answers.send(got)
