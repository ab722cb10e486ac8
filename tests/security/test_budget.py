"""Bus load and response times of the authenticated schedule."""

from __future__ import annotations

import pytest

from can_protocol.budget import busload, classic_frame_bits
from can_protocol.secoc.budget import (
    ScheduledFrame,
    authenticated_busload,
    authenticated_frames,
    response_times,
)


def test_without_authentication_it_is_the_contracts_schedule() -> None:
    for kind in ("hil", "robot"):
        for fd in (False, True):
            r = authenticated_busload(500.0, kind, fd)
            assert r["unauthenticated_load"] == pytest.approx(
                busload(500.0, kind, fd=fd)["worst_case_load"], abs=1e-6)


def test_classic_at_500_hz_fits_0_55_and_the_safe_state_within_20_ms() -> None:
    r = authenticated_busload(500.0, "hil")
    assert r["unauthenticated_load"] == pytest.approx(0.496, abs=5e-4)
    assert 0.53 < r["worst_case_load"] <= 0.55 and r["fits_budget"]
    assert r["safe_state_latency_s"] <= 0.020
    assert r["torque_wcrt_s"] < 0.001
    names = [f["name"] for f in r["frames"]]
    assert sum(n.startswith("AuthWindow") for n in names) == 5  # 4 in the robot schedule
    assert sum(n.startswith("AuthWindow") for n in (
        f["name"] for f in authenticated_busload(500.0, "robot")["frames"])) == 4
    assert "AuthPdu_Bench" in names and "AuthPdu_Localizer" in names


def test_fd_at_500_hz_fits_0_50() -> None:
    r = authenticated_busload(500.0, "hil", fd=True)
    assert r["worst_case_load"] <= 0.50 and r["fits_budget"]
    assert r["safe_state_latency_s"] < 0.003
    by = {f["name"]: f for f in r["frames"]}
    assert by["ImuGyro"]["bytes"] == 20 and by["TorqueCmd_M0"]["bytes"] == 16
    assert by["EStop_Bench"]["bytes"] == 3


def test_response_time_textbook_cases() -> None:
    c = classic_frame_bits(8) / 1e6
    one = [ScheduledFrame("a", 1, 8, 100.0, c)]
    assert response_times(one)["a"] == pytest.approx(c)
    two = [ScheduledFrame("hi", 1, 8, 100.0, c), ScheduledFrame("lo", 2, 8, 100.0, c)]
    r = response_times(two)
    assert r["hi"] == pytest.approx(2 * c)   # blocked by the lower frame once
    assert r["lo"] == pytest.approx(2 * c)   # waits for the higher one
    with pytest.raises(ValueError, match="overloads"):
        response_times([ScheduledFrame("x", 1, 8, 1e4, c)])


def test_inframe_messages_grow_by_their_trailer() -> None:
    frames = {f.name: f for f in authenticated_frames(500.0, "hil")}
    plain = {f.name: f for f in authenticated_frames(500.0, "hil", authenticated=False)}
    assert frames["ArmCmd_Controller"].data_bytes == plain["ArmCmd_Controller"].data_bytes + 4
    assert frames["ImuGyro"].data_bytes == plain["ImuGyro"].data_bytes == 8
