"""The CAN FD frame-length formula (can_protocol.moteus_budget) on hand-counted frames,
and the moteus bus-load schedule."""

from __future__ import annotations

import pytest

from can_protocol.budget import fd_frame_time_s as contract_fd_time
from can_protocol.moteus_budget import fd_frame_bits, fd_frame_time_s, moteus_busload


def test_hand_counted_frames():
    # 29-bit id, 32 bytes: A = 37, D = 261, S = floor(297 / 4) = 74, S_A = 9;
    # nominal 37 + 9 + 12 = 58; data 261 + 65 + 4 + 21 + 7 + 1 = 359
    assert fd_frame_bits(32, extended=True) == (58, 359)
    # 11-bit id, 8 bytes: A = 17, D = 69, S = 21, S_A = 4; nominal 33; data 69 + 17 + 28
    assert fd_frame_bits(8, extended=False) == (33, 114)
    # 20 bytes is a valid length (CRC-21); 13 bytes rounds up to 16 (CRC-17)
    assert fd_frame_bits(13) == fd_frame_bits(16)
    assert fd_frame_bits(20)[1] - fd_frame_bits(16)[1] == 32 + 8 + 4 + 1
    assert fd_frame_time_s(32, 1e6, 5e6) == pytest.approx(58e-6 + 359 / 5e6)


@pytest.mark.parametrize("n", [0, 1, 8, 12, 16, 20, 32, 48, 64])
def test_11_bit_frames_agree_with_the_contract_budget(n):
    assert fd_frame_time_s(n, 1e6, 5e6, extended=False) == pytest.approx(
        contract_fd_time(n, 1e6, 5e6), rel=1e-12)


def test_schedule_is_affine_in_the_rate():
    a, b = moteus_busload(500.0), moteus_busload(1000.0)
    assert b["worst_case_load"] > a["worst_case_load"]
    assert a["max_rate_hz_within_budget"] == b["max_rate_hz_within_budget"]
    fd = moteus_busload(1000.0, "robot", contract_fd=True)
    assert fd["contract_format"] == "can_fd_brs"
    assert fd["worst_case_load"] < moteus_busload(1000.0, "robot")["worst_case_load"]
    with pytest.raises(ValueError):
        moteus_busload(500.0, data_bitrate=500_000)
