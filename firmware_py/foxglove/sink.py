"""Messages of :mod:`firmware_py.foxglove.convert` into foxglove-sdk channels.

One :class:`ChannelSink` per foxglove :class:`~foxglove.Context`: whatever sinks the
context has (an MCAP writer, a WebSocket server) receive every message. JSON channels
carry their JSON schema (encoding ``jsonschema``), the others Foxglove's well-known
protobuf schemas, the SDK's own (those of its typed channels); their messages are the
SDK's message objects, encoded here, or bytes encoded already.
"""

from __future__ import annotations

import json
from collections import defaultdict
from collections.abc import Callable, Iterable, Mapping
from typing import Any

import foxglove
from foxglove.messages import FrameTransform, Log, SceneUpdate

from firmware_py.foxglove.convert import ChannelSpec, Out

__all__ = ["ChannelSink"]

#: json.dumps without its per-call set-up (the exporter writes millions of messages)
_ENCODE = json.JSONEncoder(separators=(",", ":"), check_circular=False).encode
_WELL_KNOWN = {"foxglove.Log": Log, "foxglove.FrameTransform": FrameTransform,
               "foxglove.SceneUpdate": SceneUpdate}


class ChannelSink:
    """Creates each channel at its first message (or all at once: :meth:`advertise`).

    Parameters
    ----------
    context : the foxglove context the channels belong to; specs : topic -> spec.
    """

    def __init__(self, context: foxglove.Context, specs: Mapping[str, ChannelSpec]) -> None:
        self.context = context
        self.specs = dict(specs)
        self.channels: dict[str, object] = {}
        self.counts: defaultdict[str, int] = defaultdict(int)
        #: topic -> its log call, for the topics logged so far (:meth:`log_of`)
        self.logs: dict[str, Callable[[Any, int], None]] = {}

    def channel(self, topic: str) -> object:
        """The channel of ``topic`` (created on first use)."""
        ch = self.channels.get(topic)
        if ch is None:
            spec = self.specs[topic]          # KeyError: a topic without a spec is a bug
            if spec.schema is None:
                ch = foxglove.Channel(topic, schema=_WELL_KNOWN[spec.schema_name].get_schema(),
                                      message_encoding="protobuf", context=self.context)
            else:
                schema = foxglove.Schema(name=spec.schema_name, encoding="jsonschema",
                                         data=json.dumps(spec.schema).encode())
                ch = foxglove.Channel(topic, schema=schema, message_encoding="json",
                                      context=self.context)
            self.channels[topic] = ch
        return ch

    def advertise(self, topics: Iterable[str] | None = None) -> None:
        """Create the channels of ``topics`` (default: every spec) before any message, so
        that a live client sees them all from the start."""
        for topic in self.specs if topics is None else topics:
            self.channel(topic)

    def write(self, outs: Iterable[Out]) -> None:
        """Log each message at its own log time (dicts as JSON, the SDK's message objects
        as protobuf; bytes are encoded already)."""
        logs, counts = self.logs, self.counts
        for topic, msg, log_time in outs:
            log = logs.get(topic) or self.log_of(topic)
            kind = type(msg)
            if kind is dict:
                msg = _ENCODE(msg).encode()
            elif kind is not bytes:
                msg = msg.encode()
            log(msg, log_time)
            counts[topic] += 1

    def log_of(self, topic: str) -> Callable[[Any, int], None]:
        """The channel's own log call of encoded messages, ``log(data, log_time)`` (not
        counted in :attr:`counts`): the SDK's native one (its Python wrapper checks the
        message's type again on every call)."""
        log = self.logs.get(topic)
        if log is not None:
            return log
        ch: Any = self.channel(topic)
        log = self.logs[topic] = ch.base.log
        return log

    def close(self) -> None:
        """Close every channel (a live server tells its clients they are gone)."""
        for ch in self.channels.values():
            ch.close()                                                  # type: ignore[attr-defined]
