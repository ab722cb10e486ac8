"""The CubeMars bus-load schedule (can_protocol.cubemars_budget): hand-counted loads and
``can-protocol busload --drives cubemars``."""

from __future__ import annotations

import json

import pytest

from can_protocol.budget import classic_frame_bits
from can_protocol.cli import main
from can_protocol.cubemars_budget import cubemars_busload


def test_hand_counted_load_at_500_hz():
    r = cubemars_busload(500.0, "hil")
    by = {f["name"]: f for f in r["frames"]}
    eight = classic_frame_bits(8)
    assert eight == 135                      # 11-bit id, 8 bytes, worst-case stuffing
    # a command and a reply per drive per period: 4 * 500 * 135 bits of 1e6 per second
    assert by["MIT command"]["load"] + by["MIT reply"]["load"] == pytest.approx(
        4 * 500 * 135 / 1e6)
    assert r["worst_case_load"] == pytest.approx(sum(f["load"] for f in r["frames"]), abs=1e-5)
    # with the lock-step frames the bus is over its half at 500 Hz; without them it fits
    assert not r["fits_budget"] and r["max_rate_hz_within_budget"] < 500.0
    robot = cubemars_busload(500.0, "robot")
    assert robot["fits_budget"] and robot["max_rate_hz_within_budget"] > 500.0
    with pytest.raises(ValueError):
        cubemars_busload(0.0)


def test_busload_subcommand(capsys):
    assert main(["busload", "--drives", "cubemars", "--schedule", "robot", "--check"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["drives"] == "cubemars" and out["format"] == "classic"
    assert main(["busload", "--drives", "cubemars", "--check"]) == 1
    capsys.readouterr()
    assert main(["busload", "--drives", "cubemars", "--fd"]) == 2
    assert "classic CAN" in capsys.readouterr().err
