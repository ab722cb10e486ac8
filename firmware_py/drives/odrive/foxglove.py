"""The ODrive axes' frames as Foxglove channels: every CANSimple message of the drives'
nodes decoded with the rendered CANSimple DBC, one channel per message."""

from __future__ import annotations

import can
import cantools

import can_protocol.odrive as od
from firmware_py.drives.odrive.panel import ODrivePanel
from firmware_py.foxglove import schema as sc
from firmware_py.foxglove import topics as tp
from firmware_py.foxglove.convert import ChannelSpec, Out, decoded_frame, ns

__all__ = ["ODriveChannels"]


class ODriveChannels:
    """The channels of ``panel``'s drives (:class:`firmware_py.foxglove.convert.DriveChannels`)."""

    def __init__(self, panel: ODrivePanel) -> None:
        nodes = [jd.node for jd in panel.joints]
        db = cantools.database.load_string(od.render_odrive_dbc(nodes, panel.fw))
        self.messages = {m.frame_id: m for m in db.messages}

    def specs(self) -> dict[str, ChannelSpec]:
        out = {}
        for message in self.messages.values():
            topic = tp.message_topic(message.name)
            out[topic] = ChannelSpec(topic, sc.schema_name(message.name, "odrive"),
                                     sc.dbc_message_schema(message, "odrive"))
        return out

    def rows(self, msg: can.Message, t: float) -> list[Out]:
        message = self.messages.get(msg.arbitration_id)
        if message is None:
            return []
        integrity = "ok" if len(msg.data) == message.length else "dlc"
        return [Out(tp.message_topic(message.name), decoded_frame(message, msg, t, integrity),
                    ns(t))]
