"""Freshness values: reconstruction from the truncated bits (carry on wrap), the
acceptance window and the trip boundary."""

from __future__ import annotations

import pytest

from can_protocol.secoc.freshness import (
    RxFreshness,
    TxFreshness,
    counter_of,
    full_fv,
    reconstruct,
    trip_of,
)


def test_layout_trip_above_counter() -> None:
    fv = full_fv(0xABCDEF, 0x12_3456_789A)
    assert fv == 0xABCDEF_12_3456_789A and trip_of(fv) == 0xABCDEF
    assert counter_of(fv) == 0x12_3456_789A


@pytest.mark.parametrize(("latest", "low", "expected"), [
    (0x100, 0x01, 0x101),    # next frame
    (0x105, 0x09, 0x109),    # three lost
    (0x1FE, 0x00, 0x200),    # the low bits wrapped: carry into the high bits
    (0x1FF, 0xFF, 0x2FF),    # the same low bits again is a full wrap ahead, never equal
    (0x1FF, 0x02, 0x202),
])
def test_reconstruct_takes_the_smallest_value_above_latest(latest, low, expected) -> None:
    assert reconstruct(latest, low, 8) == expected
    assert reconstruct(latest, low, 8) > latest


def test_reconstruct_without_fv_bits_is_the_next_value() -> None:
    assert reconstruct(41, 0, 0) == 42


def test_acceptance_window_and_no_state_before_sync() -> None:
    rx = RxFreshness(window=16)
    assert rx.candidate(0, 8) is None              # no sync yet
    rx.start_trip(7)
    assert rx.candidate(0, 8) == full_fv(7, 0)     # the trip's first frame
    rx.accept(full_fv(7, 100))
    assert rx.candidate(116 & 0xFF, 8) == full_fv(7, 116)   # 16 ahead: inside
    assert rx.candidate(117 & 0xFF, 8) is None              # 17 ahead: outside
    assert rx.candidate(90, 8) is None             # a replay of message 90: 246 ahead


def test_the_counter_never_carries_into_the_next_trip() -> None:
    rx = RxFreshness(window=16)
    rx.start_trip(3)
    rx.accept(full_fv(3, (1 << 40) - 2))
    assert rx.candidate(0xFF, 8) == full_fv(3, (1 << 40) - 1)
    rx.accept(full_fv(3, (1 << 40) - 1))
    assert rx.candidate(0x00, 8) is None           # trip 4 needs its sync


def test_tx_counts_from_zero_in_every_trip() -> None:
    tx = TxFreshness()
    tx.start_trip(2)
    assert [tx.next(), tx.next()] == [full_fv(2, 0), full_fv(2, 1)]
    tx.start_trip(3)
    assert tx.next() == full_fv(3, 0)
