"""The outcome of checking one authenticated frame."""

from __future__ import annotations

import enum
from typing import NamedTuple

__all__ = ["AuthStatus", "Verified"]


class AuthStatus(enum.Enum):
    """What a receiver learnt about a frame's authenticity.

    OK: the MAC matches under a fresh freshness value. BAD_MAC: it does not (a forgery,
    a frame under another key, or a stream window with a frame added or missing).
    STALE: the freshness value is not newer than the last accepted one (a replay) or is
    beyond the acceptance window. UNAUTHENTICATED: no MAC where one is needed (a plain
    frame, a frame too short for its trailer, or a stream without freshness sync yet).
    UNKNOWN_KEY: a freshness sync names a key id the key file does not hold. PENDING: a
    frame covered by a stream authenticator that has not arrived yet (used, not verified).
    """

    OK = "ok"
    BAD_MAC = "bad_mac"
    STALE = "stale"
    UNAUTHENTICATED = "unauthenticated"
    UNKNOWN_KEY = "unknown_key"
    PENDING = "pending"


class Verified(NamedTuple):
    """A checked frame: its status, the authentic payload when OK, the full FV."""

    status: AuthStatus
    payload: bytes | None = None
    fv: int | None = None
