"""Shared pieces of the drive tests: the ODrive demo scenario with changes, frame picks."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import can

import can_protocol.odrive as od
from hil_bench.hil.setup import scenario_with

ODRIVE_TOML = (Path(__file__).resolve().parents[2] / "hil_bench" / "scenarios"
               / "hil_demo_odrive.toml").read_text()
NODES = (1, 3)
T = 0.002


def odrive_scenario(changes: dict[str, dict[str, Any]] | None = None):
    """The shipped ODrive demo scenario with keys changed per table."""
    return scenario_with(changes or {}, ODRIVE_TOML)


def torque_commands(frames: list[can.Message], fw: str = "0.6") -> list[tuple[float, int, float]]:
    """(time, node, motor torque) of every Set_Input_Torque in bus order."""
    decode = od.CODECS[fw][od.Cmd.SET_INPUT_TORQUE].decode
    out = []
    for m in frames:
        node, cmd = od.split_id(m.arbitration_id)
        if node in NODES and cmd == od.Cmd.SET_INPUT_TORQUE and not m.is_remote_frame:
            out.append((m.timestamp, node, decode(bytes(m.data)).input_torque))
    return out


def heartbeats(frames: list[can.Message], fw: str = "0.6") -> list[tuple[float, int, Any]]:
    decode = od.CODECS[fw][od.Cmd.HEARTBEAT].decode
    return [(m.timestamp, m.arbitration_id >> 5, decode(bytes(m.data))) for m in frames
            if m.arbitration_id >> 5 in NODES and m.arbitration_id & 0x1F == od.Cmd.HEARTBEAT
            and not m.is_remote_frame]


def zero_from(frames: list[can.Message]) -> float:
    """Earliest time from which every torque command to both drives is exactly zero."""
    cmds = torque_commands(frames)
    t_zero = cmds[-1][0] if cmds else 0.0
    for t, _, value in reversed(cmds):
        if value != 0.0:
            break
        t_zero = t
    return t_zero


MOTEUS_TOML = (Path(__file__).resolve().parents[2] / "hil_bench" / "scenarios"
               / "hil_demo_moteus.toml").read_text()


def moteus_scenario(changes: dict[str, dict[str, Any]] | None = None):
    """The shipped moteus demo scenario with keys changed per table."""
    return scenario_with(changes or {}, MOTEUS_TOML)


def moteus_torques(frames: list[can.Message]) -> list[tuple[float, int, float | None]]:
    """(time, servo, feed-forward torque or None for a frame without one) of every frame
    the controller sends to a moteus servo, parsed by the moteus package."""
    import moteus
    out = []
    for m in frames:
        if m.is_extended_id and m.arbitration_id & 0x8000 and m.arbitration_id & 0x7F in NODES:
            cmd = moteus.parse_registers(bytes(m.data)).command
            out.append((m.timestamp, m.arbitration_id & 0x7F,
                        cmd.get(moteus.Register.COMMAND_FEEDFORWARD_TORQUE)))
    return out


def moteus_replies(frames: list[can.Message]) -> list[tuple[float, int, dict]]:
    """(time, servo, registers) of every reply of a servo, parsed by the moteus package."""
    import moteus
    return [(m.timestamp, (m.arbitration_id >> 8) & 0x7F,
             moteus.parse_registers(bytes(m.data)).response) for m in frames
            if m.is_extended_id and not m.arbitration_id & 0x8000
            and (m.arbitration_id >> 8) & 0x7F in NODES]


def moteus_zero_from(frames: list[can.Message]) -> float:
    """Earliest time from which no frame to a servo carries a non-zero torque."""
    cmds = moteus_torques(frames)
    t_zero = cmds[-1][0] if cmds else 0.0
    for t, _, value in reversed(cmds):
        if value not in (None, 0.0):
            break
        t_zero = t
    return t_zero
