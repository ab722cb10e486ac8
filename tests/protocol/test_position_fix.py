"""The PositionFix frame and the Degraded bit of ControllerStatus (sphere-1.3)."""

from __future__ import annotations

import math

import pytest

import can_protocol as cp
from can_protocol.dbc import load_database

BUS = cp.BusConfig()


def _roundtrip(**kw):
    msg = cp.Sender(BUS, own_node=BUS.localizer).position_fix(**kw)
    return msg, cp.Receiver(BUS).decode(msg)


def test_position_fix_roundtrip_and_cantools_agree() -> None:
    msg, fix = _roundtrip(x_m=1.234, y_m=-2.5, std_m=0.005, age_s=0.041, heading_rad=-0.1)
    assert msg.arbitration_id == 12 << 6 | 6 and msg.dlc == 8
    assert (fix.x_m, fix.y_m) == (1.234, -2.5)
    assert fix.age_s == pytest.approx(0.040)                  # 2 ms steps
    assert cp.fix_std_m(fix.quality) >= 0.005 > cp.fix_std_m(fix.quality - 1)
    assert fix.heading_valid == 1
    assert fix.heading_rad == pytest.approx(2 * math.pi - 0.1, abs=math.pi / 1024)
    ref = load_database().decode_message(msg.arbitration_id, bytes(msg.data))
    assert ref["X"] == pytest.approx(fix.x_m) and ref["Y"] == pytest.approx(fix.y_m)
    assert ref["Age"] == pytest.approx(fix.age_s) and ref["Quality"] == fix.quality
    assert ref["Heading"] == pytest.approx(fix.heading_rad)


def test_position_fix_limits() -> None:
    _, fix = _roundtrip(x_m=0.0, y_m=0.0, std_m=1.0, age_s=5.0)
    assert fix.quality == 15 and fix.age_s == pytest.approx(0.254) and fix.heading_valid == 0
    with pytest.raises(cp.EncodeError):
        _roundtrip(x_m=20.0, y_m=0.0, std_m=0.005, age_s=0.0)     # beyond +-16.383 m
    for bad in ({"std_m": -1.0}, {"age_s": -0.1}, {"x_m": math.nan}):
        kw = {"x_m": 0.0, "y_m": 0.0, "std_m": 0.005, "age_s": 0.0} | bad
        with pytest.raises(cp.EncodeError):
            _roundtrip(**kw)


def test_corrupted_fix_rejected() -> None:
    msg, _ = _roundtrip(x_m=0.5, y_m=0.5, std_m=0.005, age_s=0.02)
    data = bytearray(msg.data)
    data[3] ^= 0x10
    msg.data = data
    with pytest.raises(cp.FrameRejected):
        cp.Receiver(BUS).decode(msg)


def test_status_degraded_bit_and_old_frames() -> None:
    tx = cp.Sender(BUS, own_node=BUS.controller)
    rx = cp.Receiver(BUS)
    on = rx.decode(tx.controller_status(cp.ControllerState.RUNNING, cp.FaultReason.NONE,
                                        degraded=True))
    assert on.degraded == 1 and on.state == cp.ControllerState.RUNNING
    off = tx.controller_status(cp.ControllerState.ESTOP, cp.FaultReason.ESTOP)
    assert rx.decode(off).degraded == 0
    # bit 15 clear: what a sphere-1.2 sender put there (State <= 6 never set it)
    assert bytes(off.data)[1] & 0x80 == 0
