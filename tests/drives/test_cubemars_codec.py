"""The CubeMars MIT-mode codec: vectors packed by hand from the manual's layout (AK80-9
ranges), the special frames, clamping and rounding; and the layout against
``tmotorcancontrol`` 1.2.6 (``TMotorCANControl.mit_can.CAN_Manager``'s packing and
parsing functions, called on a stand-in: constructing a ``CAN_Manager`` runs
``sudo ip link``)."""

from __future__ import annotations

import random
from types import SimpleNamespace

import pytest
import TMotorCANControl.mit_can as mit

import can_protocol.cubemars as cm

AK80_9 = cm.MODELS["AK80-9"]


def test_ranges_of_the_models() -> None:
    assert AK80_9 == cm.Ranges(12.5, 50.0, 18.0, 9.0)
    assert cm.MODELS["AK80-64"] == cm.Ranges(12.5, 8.0, 144.0, 80.0)
    assert cm.MODELS["AK80-6"].v_max == 76.0


# (p, v, kp, kd, t) -> bytes; by hand: u = floor((x - x_min) (2^bits - 1) / span + 1/2)
#   p 0    : 12.5 * 65535 / 25 = 32767.5 -> 32768 = 0x8000
#   v 0    : 50 * 4095 / 100 = 2047.5 -> 2048 = 0x800
#   t 0    : 18 * 4095 / 36 = 2047.5 -> 2048 = 0x800
#   t 1    : 19 * 4095 / 36 = 2161.25 -> 2161 = 0x871
#   p 1    : 13.5 * 65535 / 25 = 35388.9 -> 35389 = 0x8A3D
#   v -2   : 48 * 4095 / 100 = 1965.6 -> 1966 = 0x7AE
#   kp 10  : 10 * 4095 / 500 = 81.9 -> 82 = 0x052
#   kd 0.5 : 0.5 * 4095 / 5 = 409.5 -> 410 = 0x19A
#   t -3   : 15 * 4095 / 36 = 1706.25 -> 1706 = 0x6AA
COMMANDS = [
    ((0.0, 0.0, 0.0, 0.0, 0.0), "80 00 80 00 00 00 08 00"),
    ((0.0, 0.0, 0.0, 0.0, 1.0), "80 00 80 00 00 00 08 71"),
    ((1.0, -2.0, 10.0, 0.5, -3.0), "8A 3D 7A E0 52 19 A6 AA"),
    # clamped to the ranges: every field at its top, then at its bottom
    ((99.0, 99.0, 999.0, 99.0, 99.0), "FF FF FF FF FF FF FF FF"),
    ((-99.0, -99.0, -1.0, -1.0, -99.0), "00 00 00 00 00 00 00 00"),
]


@pytest.mark.parametrize(("values", "hex_bytes"), COMMANDS)
def test_command_vectors(values, hex_bytes) -> None:
    data = cm.pack_command(*values, AK80_9)
    assert data == bytes.fromhex(hex_bytes)
    back = cm.unpack_command(data, AK80_9)
    for x, y, lo, hi, bits in zip(values, back, (-12.5, -50, 0, 0, -18), (12.5, 50, 500, 5, 18),
                                  (16, 12, 12, 12, 12), strict=True):
        # within half a count of the clamped value
        assert abs(min(max(x, lo), hi) - y) <= 0.5 * (hi - lo) / ((1 << bits) - 1) + 1e-12


def test_torque_command_is_pack_command_with_zero_gains() -> None:
    tc = cm.TorqueCommand(AK80_9)
    assert tc.data(1.0) == bytes.fromhex("80 00 80 00 00 00 08 71")
    rng = random.Random(3)
    for t in [rng.uniform(-20.0, 20.0) for _ in range(2000)] + [-18.0, 18.0, 0.0]:
        assert tc.data(t) == cm.pack_command(0.0, 0.0, 0.0, 0.0, t, AK80_9)
    assert tc.data(float("nan")) == tc.data(0.0)
    with pytest.raises(ValueError, match="finite"):
        cm.pack_command(0.0, 0.0, 0.0, 0.0, float("nan"), AK80_9)


def test_special_frames() -> None:
    assert cm.ENTER_MOTOR_MODE == bytes.fromhex("FF FF FF FF FF FF FF FC")
    assert cm.EXIT_MOTOR_MODE == bytes.fromhex("FF FF FF FF FF FF FF FD")
    assert cm.SET_ZERO == bytes.fromhex("FF FF FF FF FF FF FF FE")
    msg = cm.message(10, cm.ENTER_MOTOR_MODE, timestamp=1.5)
    assert (msg.arbitration_id, msg.is_extended_id, msg.dlc, msg.timestamp) == (10, False, 8, 1.5)


def test_reply_vectors() -> None:
    # id 10; position u 0 -> -12.5; velocity u 0 -> -50; torque u 0xFFF -> 18; 35 C; error 1
    r = cm.unpack_reply(bytes.fromhex("0A 00 00 00 0F FF 23 01"), AK80_9)
    assert r == cm.Reply(10, -12.5, -50.0, 18.0, 35, 1)
    assert cm.error_name(r.error) == "OVER_TEMPERATURE"
    # position u 0xFFFF -> 12.5; velocity and torque u 0x800 -> 2048 * span / 4095 - max
    r = cm.unpack_reply(bytes.fromhex("0B FF FF 80 08 00"), AK80_9)
    assert r.motor_id == 11 and r.position == 12.5
    assert r.velocity == 2048 * 100.0 / 4095 - 50.0
    assert r.torque == 2048 * 36.0 / 4095 - 18.0
    assert r.temperature is None and r.error is None
    assert cm.pack_reply(10, -12.5, -50.0, 18.0, 35, 1, AK80_9) == bytes.fromhex(
        "0A 00 00 00 0F FF 23 01")
    with pytest.raises(ValueError, match="6 or 8"):
        cm.unpack_reply(bytes(7), AK80_9)
    assert [cm.error_name(k) for k in range(1, 8)] == [
        "OVER_TEMPERATURE", "OVER_CURRENT", "OVER_VOLTAGE", "UNDER_VOLTAGE", "ENCODER_FAULT",
        "PHASE_CURRENT_UNBALANCE", "ERROR_7"]


def test_wrap_position() -> None:
    assert cm.wrap_position(12.6, 12.5) == pytest.approx(-12.4)
    assert cm.wrap_position(-12.6, 12.5) == pytest.approx(12.4)
    assert cm.wrap_position(3.0, 12.5) == 3.0


# -- against tmotorcancontrol ---------------------------------------------------------------
def _their_command(p, v, kp, kd, t) -> bytes:
    sent = []
    stand_in = SimpleNamespace(send_MIT_message=lambda motor_id, data: sent.append(data))
    mit.CAN_Manager.MIT_controller(stand_in, 1, "AK80-9", p, v, kp, kd, t)
    return bytes(sent[0])


def test_their_ranges_are_ours() -> None:
    for name, r in cm.MODELS.items():
        theirs = mit.MIT_Params[name]
        assert (theirs["P_max"], theirs["V_max"], theirs["T_max"], theirs["GEAR_RATIO"]) == r
        assert (theirs["Kp_max"], theirs["Kd_max"]) == (cm.KP_MAX, cm.KD_MAX)
    assert set(mit.MIT_Params["ERROR_CODES"]) - {0} == set(cm.ERROR_NAMES)


def test_their_replies_parse_as_ours() -> None:
    rng = random.Random(5)
    stand_in = SimpleNamespace(debug=False)
    for n in (8, 6) * 500:
        data = bytes(rng.randrange(256) for _ in range(n))
        theirs = mit.CAN_Manager.parse_MIT_message(stand_in, data, "AK80-9")
        ours = cm.unpack_reply(data, AK80_9)
        assert (ours.position, ours.velocity, ours.torque, ours.temperature, ours.error) \
            == tuple(theirs)


def test_their_commands_have_our_layout_and_are_within_a_count() -> None:
    rng = random.Random(7)
    top = (65535, 4095, 4095, 4095, 4095)
    for _ in range(2000):
        values = (rng.uniform(-13, 13), rng.uniform(-52, 52), rng.uniform(0, 500),
                  rng.uniform(0, 5), rng.uniform(-19, 19))
        theirs = _their_command(*values)
        ours = cm.pack_command(*values, AK80_9)
        # the same fields in the same bits: their bytes decode by our layout to the value
        # of their counts, which differ from ours by at most one (their encoding truncates
        # over 2^bits steps, ours rounds over 2^bits - 1)
        a, b = cm.unpack_command(theirs, AK80_9), cm.unpack_command(ours, AK80_9)
        for x, y, span, n in zip(a, b, (25.0, 100.0, 500.0, 5.0, 36.0), top, strict=True):
            assert abs(x - y) <= span / n * (1 + 1e-9)
    # and where both encodings give the same counts, the same bytes
    assert _their_command(-12.5, -50.0, 0.0, 0.0, -18.0) == cm.pack_command(
        -12.5, -50.0, 0.0, 0.0, -18.0, AK80_9)
