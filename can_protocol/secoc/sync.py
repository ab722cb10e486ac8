"""The authenticated freshness sync (``FreshnessSync_<node>``, 8 bytes).

Byte 0: key id (bits 0..3) and the request flag (bit 4); bytes 1..3: the sender's trip
counter (little-endian, 24 bits); bytes 4..7: the leading 32 bits of the CMAC over the
sync's data ID, bytes 0..3 and the full FV ``trip << 40``. A node sends one when it
starts a trip: at every start, after a bus-off, and when a valid request asks for it;
a request (flag set) is what a restarted node sends, and every other sender answers it
with a new trip of its own. The trip is the sync's own freshness: a receiver accepts a
sync only when its trip is above the last one it accepted from that node (persisted),
so neither yesterday's syncs nor a replayed request are taken.
"""

from __future__ import annotations

from typing import NamedTuple

from can_protocol.secoc.freshness import TRIP_MAX, full_fv
from can_protocol.secoc.keys import KeyRing
from can_protocol.secoc.mac import MacEngine, authenticator_input
from can_protocol.secoc.status import AuthStatus

__all__ = ["SYNC_MAC_BITS", "SyncResult", "build_sync", "engines_of", "sync_data_id",
           "verify_sync"]

SYNC_MAC_BITS = 32
SYNC_FUNCTION = 17


def sync_data_id(node: int) -> int:
    """The SecOC data ID of node ``node``'s sync (its function-major identifier)."""
    return SYNC_FUNCTION << 6 | node


class SyncResult(NamedTuple):
    """A checked sync: status, and when it verified the trip, key id and request flag."""

    status: AuthStatus
    trip: int | None = None
    key_id: int | None = None
    request: bool = False


def build_sync(engine: MacEngine, node: int, trip: int, request: bool = False) -> bytes:
    """The sync payload of node ``node`` for trip ``trip`` under ``engine``'s key."""
    if not 1 <= trip <= TRIP_MAX:
        raise ValueError(f"trip must be in 1..{TRIP_MAX}, got {trip!r}")
    head = bytes((engine.key_id | (0x10 if request else 0),)) + trip.to_bytes(3, "little")
    mac = engine.mac(authenticator_input(sync_data_id(node), head, full_fv(trip, 0)),
                     SYNC_MAC_BITS)
    return head + mac.to_bytes(4, "big")


def verify_sync(engines: dict[int, MacEngine], node: int, data: bytes,
                last_trip: int) -> SyncResult:
    """Check node ``node``'s sync against the keys (id -> engine) and the last trip
    accepted from it; never raises."""
    if len(data) != 8 or data[0] & 0xE0:
        return SyncResult(AuthStatus.UNAUTHENTICATED)
    key_id, request = data[0] & 0x0F, bool(data[0] & 0x10)
    engine = engines.get(key_id)
    if engine is None:
        return SyncResult(AuthStatus.UNKNOWN_KEY, key_id=key_id)
    trip = int.from_bytes(data[1:4], "little")
    expected = engine.mac(authenticator_input(sync_data_id(node), bytes(data[:4]),
                                              full_fv(trip, 0)), SYNC_MAC_BITS)
    if expected != int.from_bytes(data[4:8], "big"):
        return SyncResult(AuthStatus.BAD_MAC, key_id=key_id)
    if trip <= last_trip:
        return SyncResult(AuthStatus.STALE, trip, key_id, request)
    return SyncResult(AuthStatus.OK, trip, key_id, request)


def engines_of(keys: KeyRing) -> dict[int, MacEngine]:
    """A MAC engine per key of the key file."""
    return {i: MacEngine(k) for i, k in keys.keys.items()}
