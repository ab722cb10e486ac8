"""Shared pieces of the CubeMars tests: the demo scenario with changes, frame picks."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import can

import can_protocol.cubemars as cm
from hil_bench.hil.setup import scenario_with

CUBEMARS_TOML = (Path(__file__).resolve().parents[2] / "hil_bench" / "scenarios"
                 / "hil_demo_cubemars.toml").read_text()
NODES = (10, 11)
MASTER = 0
AK80_9 = cm.MODELS["AK80-9"]
T = 0.002


def cubemars_scenario(changes: dict[str, dict[str, Any]] | None = None):
    """The shipped CubeMars demo scenario with keys changed per table."""
    return scenario_with(changes or {}, CUBEMARS_TOML)


def to_drives(frames: list[can.Message]) -> list[tuple[float, int, bytes]]:
    """(time, motor id, data) of every frame the controller sends to a drive."""
    return [(m.timestamp, m.arbitration_id, bytes(m.data)) for m in frames
            if not m.is_extended_id and m.arbitration_id in NODES]


def replies(frames: list[can.Message]) -> list[tuple[float, cm.Reply]]:
    """(time, reply) of every reply on the master id, decoded."""
    return [(m.timestamp, cm.unpack_reply(bytes(m.data), AK80_9)) for m in frames
            if not m.is_extended_id and m.arbitration_id == MASTER and len(m.data) == 8]


def commanded_torques(frames: list[can.Message]) -> list[tuple[float, int, float]]:
    """(time, motor id, feed-forward torque) of every command (not special frames)."""
    return [(t, n, cm.unpack_command(d, AK80_9).torque) for t, n, d in to_drives(frames)
            if d not in cm.SPECIAL]


def zero_from(frames: list[can.Message]) -> float:
    """Earliest time from which every command to both drives has the encoded zero
    torque (the count nearest 0: 2048 of 4095, +4.4 mN m)."""
    zero = cm.unpack_command(cm.TorqueCommand(AK80_9).data(0.0), AK80_9).torque
    cmds = commanded_torques(frames)
    t_zero = cmds[-1][0] if cmds else 0.0
    for t, _, value in reversed(cmds):
        if value != zero:
            break
        t_zero = t
    return t_zero
