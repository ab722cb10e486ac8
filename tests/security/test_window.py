"""The classic-CAN stream authenticator: a window of frames verified at once, and every
way a window can be wrong (forged, replayed, lost, extra frames, a stale or missing
authenticator, a restart)."""

from __future__ import annotations

import random

from can_protocol.secoc import AuthStatus, WindowReceiver, WindowSender

AUTH = 0x3C4                      # AuthWindow_Imu
GYRO, ACCEL, MAG = 0x104, 0x144, 0x184
STREAMS = (GYRO, ACCEL, MAG)
N = 6


def _pair(trip: int = 1):
    tx = WindowSender(AUTH, STREAMS)
    rx = WindowReceiver(AUTH, STREAMS, max_frames=3 * N + 2)
    tx.start_trip(trip)
    rx.start_trip(trip)
    return tx, rx


def _period(tx: WindowSender, rx: WindowReceiver | None, k: int, mag: bool = False):
    rng = random.Random(k)
    frames = [(GYRO, rng.randbytes(8)), (ACCEL, rng.randbytes(8))]
    if mag:
        frames.append((MAG, rng.randbytes(8)))
    for data_id, payload in frames:
        tx.cover(data_id, payload)
        if rx is not None:
            assert rx.observe(data_id, payload) is AuthStatus.PENDING
    return frames


def test_genuine_windows_verify(engine) -> None:
    tx, rx = _pair()
    for w in range(50):  # across a wrap of the 8-bit window counter
        for k in range(N):
            _period(tx, rx, w * N + k, mag=k == 3)
        result = rx.check(engine, tx.authenticator(engine))
        assert result.status is AuthStatus.OK and result.frames == 2 * N + 1


def test_interleaving_of_streams_does_not_matter(engine) -> None:
    tx, rx = _pair()
    frames = [(GYRO, b"g%d" % k) for k in range(N)] + [(ACCEL, b"a%d" % k) for k in range(N)]
    for f in frames:
        tx.cover(*f)
    for f in sorted(frames, key=lambda f: f[1][1:]):  # the bus's order, stream by stream kept
        rx.observe(*f)
    assert rx.check(engine, tx.authenticator(engine)).status is AuthStatus.OK


def test_a_forged_or_replayed_frame_fails_its_window(engine) -> None:
    tx, rx = _pair()
    seen = []
    for k in range(N):
        seen += _period(tx, rx, k)
    assert rx.check(engine, tx.authenticator(engine)).status is AuthStatus.OK
    for k in range(N, 2 * N):
        _period(tx, rx, k)
    rx.observe(GYRO, bytes(8))          # forged, e.g. 30 rad/s with a valid E2E header
    assert rx.check(engine, tx.authenticator(engine)).status is AuthStatus.BAD_MAC
    for k in range(2 * N, 3 * N):
        _period(tx, rx, k)
    rx.observe(*seen[0])                # a genuine frame of window 0, replayed
    assert rx.check(engine, tx.authenticator(engine)).status is AuthStatus.BAD_MAC
    for k in range(3 * N, 4 * N):       # the next genuine window verifies again
        _period(tx, rx, k)
    assert rx.check(engine, tx.authenticator(engine)).status is AuthStatus.OK


def test_a_lost_frame_fails_the_window(engine) -> None:
    tx, rx = _pair()
    for k in range(N):
        _period(tx, rx if k != 2 else None, k)
    assert rx.check(engine, tx.authenticator(engine)).status is AuthStatus.BAD_MAC


def test_a_replayed_authenticator_is_stale_and_a_forged_one_bad(engine) -> None:
    tx, rx = _pair()
    for k in range(N):
        _period(tx, rx, k)
    auth = tx.authenticator(engine)
    assert rx.check(engine, auth).status is AuthStatus.OK
    assert rx.check(engine, auth).status is AuthStatus.STALE
    assert rx.check(engine, bytes((1, 0, 0, 0))).status is AuthStatus.BAD_MAC
    assert rx.check(engine, b"\x01").status is AuthStatus.UNAUTHENTICATED


def test_a_missing_authenticator_bounds_the_window(engine) -> None:
    tx, rx = _pair()
    statuses = []
    for k in range(3 * N):
        for data_id, payload in _period(tx, None, k):
            statuses.append(rx.observe(data_id, payload))
    assert statuses[: 3 * N + 2] == [AuthStatus.PENDING] * (3 * N + 2)
    assert set(statuses[3 * N + 2:]) == {AuthStatus.UNAUTHENTICATED}


def test_no_sync_means_unauthenticated_and_a_new_trip_drops_the_open_window(engine) -> None:
    rx = WindowReceiver(AUTH, STREAMS, max_frames=20)
    assert rx.observe(GYRO, bytes(8)) is AuthStatus.UNAUTHENTICATED
    tx, rx = _pair(trip=4)
    _period(tx, rx, 0)
    assert rx.start_trip(5) == 2
    tx.start_trip(5)
    _period(tx, rx, 1)
    assert rx.check(engine, tx.authenticator(engine)).status is AuthStatus.OK
    assert rx.observe(0x7FF, b"x") is AuthStatus.UNAUTHENTICATED  # not a covered message
