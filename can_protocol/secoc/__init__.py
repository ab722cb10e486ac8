"""Authenticated frames on the bus, after AUTOSAR SecOC (docs/protocol.md, "Authentication").

AES-128-CMAC (``cryptography``) over the data ID, the payload and the full freshness
value; truncated MACs and freshness values in the frames or in the frames that
authentication adds (``sphere_secoc.dbc``); freshness per stream (trip counter +
message counter) synchronised by authenticated syncs and persisted; key files. Pure:
no clock, no bus; only the key and freshness files' own load and save touch the disk.
"""

from __future__ import annotations

from can_protocol.secoc.contract import AuthSpec, Scheme, auth_table, window_periods
from can_protocol.secoc.freshness import full_fv, reconstruct
from can_protocol.secoc.keys import (
    KeyFileError,
    KeyRing,
    SecretKey,
    generate_key_file,
    load_key_file,
)
from can_protocol.secoc.mac import MacEngine, authenticator_input, truncate
from can_protocol.secoc.manager import FreshnessManager
from can_protocol.secoc.node import AuthEvent, SecureNode, open_secure_node
from can_protocol.secoc.pdu import HeldPdu, RxStream, TxStream, secured_length
from can_protocol.secoc.status import AuthStatus, Verified
from can_protocol.secoc.store import FreshnessState, FreshnessStateError, load_state, save_state
from can_protocol.secoc.sync import SyncResult, build_sync, verify_sync
from can_protocol.secoc.window import WindowReceiver, WindowResult, WindowSender

__all__ = [
    "AuthEvent",
    "AuthSpec",
    "AuthStatus",
    "FreshnessManager",
    "FreshnessState",
    "FreshnessStateError",
    "HeldPdu",
    "KeyFileError",
    "KeyRing",
    "MacEngine",
    "RxStream",
    "Scheme",
    "SecretKey",
    "SecureNode",
    "SyncResult",
    "TxStream",
    "Verified",
    "WindowReceiver",
    "WindowResult",
    "WindowSender",
    "auth_table",
    "authenticator_input",
    "build_sync",
    "full_fv",
    "generate_key_file",
    "load_key_file",
    "load_state",
    "open_secure_node",
    "reconstruct",
    "save_state",
    "secured_length",
    "truncate",
    "verify_sync",
    "window_periods",
]
