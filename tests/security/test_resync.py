"""Freshness syncs and their persistence: start, restart of the sender or the receiver,
bus-off, and a recording of an earlier day refused; the state file written atomically."""

from __future__ import annotations

import json
import os
import stat

import pytest

from can_protocol.secoc import (
    AuthStatus,
    FreshnessState,
    FreshnessStateError,
    RxStream,
    TxStream,
    load_state,
    save_state,
)

from .conftest import make_node

SENDER, RECEIVER = 4, 1
DATA_ID = 0x104


def _link(key_path, folder, create=True):
    """A sender (IMU) and a receiver (controller), one in-frame stream between them."""
    tx_node = make_node(SENDER, key_path, folder, create)
    rx_node = make_node(RECEIVER, key_path, folder, create)
    tx = tx_node.add_tx(TxStream(DATA_ID, 24, 8))
    rx = rx_node.add_rx(SENDER, RxStream(DATA_ID, 4, 24, 8))
    return tx_node, rx_node, tx, rx


def _send(tx_node, tx, k):
    return tx.secure(tx_node.tx_engine, bytes((k & 0xFF, 1, 2, 3)))


def _check(rx_node, rx, data):
    return rx.verify(rx_node.engine_for(SENDER), data).status


def test_start_sync_then_frames(key_path, tmp_path) -> None:
    tx_node, rx_node, tx, rx = _link(key_path, tmp_path)
    frame = _send(tx_node, tx, 0)
    assert _check(rx_node, rx, frame) is AuthStatus.UNAUTHENTICATED   # before any sync
    sync = tx_node.begin_trip()
    assert rx_node.on_sync(SENDER, sync).status is AuthStatus.OK
    assert [_check(rx_node, rx, _send(tx_node, tx, k)) for k in range(3)] == [AuthStatus.OK] * 3
    assert rx_node.on_sync(SENDER, sync).status is AuthStatus.STALE   # replayed sync


def test_sender_restart_starts_a_new_trip_from_its_persisted_counter(key_path, tmp_path):
    tx_node, rx_node, tx, rx = _link(key_path, tmp_path)
    rx_node.on_sync(SENDER, tx_node.begin_trip())
    old = [_send(tx_node, tx, k) for k in range(5)]
    assert all(_check(rx_node, rx, f) is AuthStatus.OK for f in old[:3])
    # the IMU restarts: a new process, the same state file
    again = make_node(SENDER, key_path, tmp_path, create=False)
    tx2 = again.add_tx(TxStream(DATA_ID, 24, 8))
    assert tx2.freshness.trip == 0              # the last run's trip is never reused
    assert _check(rx_node, rx, _send(again, tx2, 0)) is not AuthStatus.OK
    tx2.freshness.start_trip(0)
    sync = again.begin_trip(request=True)
    result = rx_node.on_sync(SENDER, sync)
    assert result.status is AuthStatus.OK and result.trip == 2 and result.request
    assert _check(rx_node, rx, _send(again, tx2, 0)) is AuthStatus.OK
    assert _check(rx_node, rx, old[3]) is AuthStatus.BAD_MAC   # the old trip's frame


def test_a_sender_without_its_state_cannot_rejoin(key_path, tmp_path) -> None:
    tx_node, rx_node, _, _ = _link(key_path, tmp_path)
    rx_node.on_sync(SENDER, tx_node.begin_trip())
    os.remove(tmp_path / f"node{SENDER}.fresh")
    with pytest.raises(FreshnessStateError, match=f"node{SENDER}.fresh"):
        make_node(SENDER, key_path, tmp_path, create=False)
    reset = make_node(SENDER, key_path, tmp_path, create=True)   # set up again: trip 1
    assert rx_node.on_sync(SENDER, reset.begin_trip()).status is AuthStatus.STALE


def test_receiver_restart_and_yesterdays_recording(key_path, tmp_path) -> None:
    tx_node, rx_node, tx, rx = _link(key_path, tmp_path)
    yesterday_sync = tx_node.begin_trip()
    rx_node.on_sync(SENDER, yesterday_sync)
    yesterday = [_send(tx_node, tx, k) for k in range(20)]
    for f in yesterday:
        assert _check(rx_node, rx, f) is AuthStatus.OK
    # today: both restart from their files; the receiver asks for a new trip
    rx_today = make_node(RECEIVER, key_path, tmp_path, create=False)
    rx2 = rx_today.add_rx(SENDER, RxStream(DATA_ID, 4, 24, 8))
    assert _check(rx_today, rx2, yesterday[0]) is AuthStatus.UNAUTHENTICATED
    assert rx_today.on_sync(SENDER, yesterday_sync).status is AuthStatus.STALE
    request = rx_today.begin_trip(request=True)
    tx_today = make_node(SENDER, key_path, tmp_path, create=False)
    tx2 = tx_today.add_tx(TxStream(DATA_ID, 24, 8))
    assert tx_today.on_sync(RECEIVER, request).request
    assert rx_today.on_sync(SENDER, tx_today.begin_trip()).status is AuthStatus.OK
    for f in yesterday:                       # the whole recording, replayed
        assert _check(rx_today, rx2, f) is not AuthStatus.OK
    assert _check(rx_today, rx2, _send(tx_today, tx2, 0)) is AuthStatus.OK


def test_bus_off_recovery_resynchronises_both_ways(key_path, tmp_path) -> None:
    tx_node, rx_node, tx, rx = _link(key_path, tmp_path)
    rx_node.on_sync(SENDER, tx_node.begin_trip())
    for k in range(10):
        assert _check(rx_node, rx, _send(tx_node, tx, k)) is AuthStatus.OK
    lost = [_send(tx_node, tx, k) for k in range(10, 60)]  # sent while the receiver was off
    assert _check(rx_node, rx, lost[-1]) is not AuthStatus.OK  # beyond the window
    request = rx_node.begin_trip(request=True)   # the receiver leaves bus-off
    assert tx_node.on_sync(RECEIVER, request).status is AuthStatus.OK
    assert rx_node.on_sync(SENDER, tx_node.begin_trip()).status is AuthStatus.OK
    assert _check(rx_node, rx, _send(tx_node, tx, 0)) is AuthStatus.OK


def test_forged_and_replayed_syncs_are_refused(key_path, tmp_path, engine) -> None:
    from can_protocol.secoc import MacEngine, SecretKey, build_sync

    tx_node, rx_node, _, _ = _link(key_path, tmp_path)
    good = tx_node.begin_trip(request=True)
    forged = bytearray(good)
    forged[1] ^= 0x40                           # a far higher trip, the MAC kept
    assert rx_node.on_sync(SENDER, bytes(forged)).status is AuthStatus.BAD_MAC
    other = build_sync(MacEngine(SecretKey(1, bytes(16))), SENDER, 9)
    assert rx_node.on_sync(SENDER, other).status is AuthStatus.BAD_MAC
    unknown = build_sync(MacEngine(SecretKey(7, bytes(16))), SENDER, 9)
    assert rx_node.on_sync(SENDER, unknown).status is AuthStatus.UNKNOWN_KEY
    assert rx_node.on_sync(SENDER, good[:7]).status is AuthStatus.UNAUTHENTICATED
    assert rx_node.on_sync(SENDER, good).status is AuthStatus.OK
    assert rx_node.on_sync(SENDER, good).status is AuthStatus.STALE
    assert rx_node.on_sync(RECEIVER, good).status is AuthStatus.BAD_MAC  # another node's
    assert rx_node.state.accepted == {SENDER: 1}


def test_state_file_is_atomic_private_and_checked(tmp_path) -> None:
    path = tmp_path / "node.fresh"
    save_state(path, FreshnessState(3, {4: 7}))
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o600
    assert load_state(path) == FreshnessState(3, {4: 7})
    assert [p.name for p in tmp_path.iterdir()] == ["node.fresh"]  # no temporary left
    path.write_text("{}")
    with pytest.raises(FreshnessStateError, match="node.fresh"):
        load_state(path)
    path.write_text(json.dumps({"format": "sphere-secoc-freshness/1", "own_trip": -1,
                                "accepted": {}}))
    with pytest.raises(FreshnessStateError, match="negative"):
        load_state(path)


def test_a_crash_while_saving_keeps_the_old_state(tmp_path, monkeypatch) -> None:
    path = tmp_path / "node.fresh"
    save_state(path, FreshnessState(3, {}))

    def crash(*_):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(OSError):
        save_state(path, FreshnessState(4, {}))
    assert load_state(path).own_trip == 3
    assert [p.name for p in tmp_path.iterdir()] == ["node.fresh"]
