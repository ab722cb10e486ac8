"""The moteus servos' frames as Foxglove channels: per servo its replies (mode and fault
by name, position, velocity, torque) and the controller's commands to it."""

from __future__ import annotations

from typing import Any

import can

import can_protocol.moteus as mo
from firmware_py.drives.moteus.panel import MoteusPanel, moteus_command
from firmware_py.foxglove import schema as sc
from firmware_py.foxglove import topics as tp
from firmware_py.foxglove.convert import ChannelSpec, Out, finite_or_none, ns

__all__ = ["MoteusChannels"]


class MoteusChannels:
    """The channels of ``panel``'s servos (:class:`firmware_py.foxglove.convert.DriveChannels`)."""

    def __init__(self, panel: MoteusPanel) -> None:
        self.panel = panel

    def specs(self) -> dict[str, ChannelSpec]:
        out = {}
        for j in range(len(self.panel.joints)):
            for kind in ("reply", "command"):
                topic = f"{tp.MOTEUS}{j}/{kind}"
                out[topic] = ChannelSpec(topic, sc.MOTEUS_SCHEMA["title"], sc.MOTEUS_SCHEMA)
        return out

    def rows(self, msg: can.Message, t: float) -> list[Out]:
        data = bytes(msg.data)
        fid = msg.arbitration_id
        j = self.panel.reply_of.get(fid)
        if j is None:
            j = self.panel.command_of[fid]
            text, ff = moteus_command(data)
            return [Out(f"{tp.MOTEUS}{j}/command", {
                "t": t, "kind": "command", "command": text, "feedforward_torque": ff}, ns(t))]
        try:
            st = mo.parse_state(data)
        except ValueError:
            st = None
        row: dict[str, Any] = {"t": t, "kind": "reply"}
        if st is not None:
            row.update(mode=mo.mode_name(st.mode), fault=mo.fault_name(st.fault) if st.fault
                       else "", position=finite_or_none(st.position),
                       velocity=finite_or_none(st.velocity), torque=finite_or_none(st.torque))
        return [Out(f"{tp.MOTEUS}{j}/reply", row, ns(t))]
