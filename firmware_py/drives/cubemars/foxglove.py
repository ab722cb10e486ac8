"""The CubeMars drives' frames as Foxglove channels: per drive its replies (error by name,
position, velocity, torque, temperature, as the drive reports them) and the controller's
frames to it (what each asks, the feed-forward torque)."""

from __future__ import annotations

from typing import Any

import can

import can_protocol.cubemars as cm
from firmware_py.drives.cubemars.panel import CubeMarsPanel, describe_command
from firmware_py.foxglove import schema as sc
from firmware_py.foxglove.convert import ChannelSpec, Out, ns

__all__ = ["CubeMarsChannels", "TOPIC", "SCHEMA"]

TOPIC = "/drives/cubemars"          # + /<joint>/reply or /<joint>/command
SCHEMA = sc.obj("sphere.CubeMarsFrame", {
    "t": sc.number("bus time", "s"),
    "kind": {"type": "string", "enum": ["reply", "command"]},
    "error": {"type": "string", "description": "the reply's error code by name ('' none)"},
    "position": sc.number("output-shaft position as reported (wrapped)", "rad", True),
    "velocity": sc.number("output-shaft velocity", "rad/s", True),
    "torque": sc.number("output-shaft torque", "N.m", True),
    "temperature": sc.number("drive temperature", "degC", True),
    "command": {"type": "string", "description": "what a frame to the drive asks for"},
    "feedforward_torque": sc.number("feed-forward torque of a command (output shaft)",
                                    "N.m", True),
})


class CubeMarsChannels:
    """The channels of ``panel``'s drives (:class:`firmware_py.foxglove.convert.DriveChannels`)."""

    def __init__(self, panel: CubeMarsPanel) -> None:
        self.panel = panel

    def specs(self) -> dict[str, ChannelSpec]:
        return {f"{TOPIC}/{j}/{kind}": ChannelSpec(f"{TOPIC}/{j}/{kind}", SCHEMA["title"],
                                                   SCHEMA)
                for j in range(len(self.panel.joints)) for kind in ("reply", "command")}

    def rows(self, msg: can.Message, t: float) -> list[Out]:
        data = bytes(msg.data)
        panel = self.panel
        if msg.arbitration_id != panel.master_id:
            j = panel.joint_of[msg.arbitration_id]
            text, ff = describe_command(data, panel.ranges)
            return [Out(f"{TOPIC}/{j}/command", {"t": t, "kind": "command", "command": text,
                                                 "feedforward_torque": ff}, ns(t))]
        j = panel.joint_of.get(data[0]) if data else None
        if j is None or len(data) not in (6, 8):
            return []
        rep = cm.unpack_reply(data, panel.ranges)
        row: dict[str, Any] = {"t": t, "kind": "reply", "position": rep.position,
                               "velocity": rep.velocity, "torque": rep.torque,
                               "temperature": rep.temperature,
                               "error": cm.error_name(rep.error) if rep.error else ""}
        return [Out(f"{TOPIC}/{j}/reply", row, ns(t))]
