"""The CubeMars drives' Foxglove channels: replies and commands on their joint's
channels, every payload valid against the family's schema."""

from __future__ import annotations

import jsonschema

import can_protocol.cubemars as cm
from firmware_py.config.drives import JointDrive
from firmware_py.drives.cubemars.config import CubeMarsDrivesConfig
from firmware_py.drives.cubemars.foxglove import SCHEMA, TOPIC
from firmware_py.foxglove import topics as tp
from firmware_py.foxglove.convert import BusChannels

AK80_9 = cm.MODELS["AK80-9"]
DRIVES = CubeMarsDrivesConfig(host_id=0, joints=(JointDrive(node=10), JointDrive(node=11)))


def _by_topic(outs: list) -> dict[str, list]:
    got: dict[str, list] = {}
    for o in outs:
        got.setdefault(o.topic, []).append(o.message)
    return got


def test_replies_and_commands_on_their_joint_channels() -> None:
    ch = BusChannels(drives=DRIVES)
    specs = ch.specs
    assert {f"{TOPIC}/{j}/{k}" for j in (0, 1) for k in ("reply", "command")} <= set(specs)
    reply = cm.message(0, cm.pack_reply(11, 1.0, -2.0, 0.5, 90, 1, AK80_9), timestamp=0.002)
    row = _by_topic(ch.feed(reply))[f"{TOPIC}/1/reply"][0]
    assert (row["kind"], row["error"], row["temperature"]) == ("reply", "OVER_TEMPERATURE", 90)
    assert abs(row["position"] - 1.0) < 25 / 65535 and abs(row["torque"] - 0.5) < 36 / 4095
    cmd = cm.message(10, cm.TorqueCommand(AK80_9).data(1.0), timestamp=0.004)
    got = _by_topic(ch.feed(cmd))
    command = got[f"{TOPIC}/0/command"][0]
    assert command["command"] == "torque +0.9978 N m"      # count 2161 of 4095
    assert abs(command["feedforward_torque"] - 1.0) < 18 / 4095
    exit_ = _by_topic(ch.feed(cm.message(10, cm.EXIT_MOTOR_MODE, timestamp=0.006)))
    assert exit_[f"{TOPIC}/0/command"][0]["command"] == "exit motor mode"
    for message in (row, command, exit_[f"{TOPIC}/0/command"][0]):
        jsonschema.validate(message, SCHEMA)
    assert tp.RAW in got
