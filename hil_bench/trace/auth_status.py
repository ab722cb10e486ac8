"""The authentication status of every frame of a trace, given the bus's key file.

A trace keeps the frames as they were on the bus, MACs, freshness values, the nodes'
syncs and stream authenticators included, so a monitor that holds the key verifies them
as a receiver did (:class:`can_protocol.secoc.node.SecureNode` with no role of its own).
Each frame gets one of:

* ``ok``: its MAC verified (in the frame, in its cryptographic PDU, or, for a frame a
  stream authenticator covers, in the authenticator that closed its window);
* ``bad_mac``: the MAC does not match: a forged frame, or a trace recorded under another
  key (then every sync is ``bad_mac`` too, and :func:`auth_statuses` says so);
* ``stale``: a replayed frame (its freshness value not newer than one already accepted);
* ``unauthenticated``: no MAC where the contract asks for one (or a frame the contract
  does not authenticate, the E-stop; or of a node before its first sync);
* ``pending``: covered by a window whose authenticator is not in the trace (its end);
* empty: a frame that is not the contract's (a drive family's own framing).
"""

from __future__ import annotations

import tempfile
from collections import Counter
from collections.abc import Callable
from pathlib import Path

import numpy as np

import can_protocol as cp
from can_protocol.secoc.contract import Scheme
from can_protocol.secoc.keys import KeyRing
from can_protocol.secoc.node import SecureNode, auth_frame_id, contract_table, role_nodes
from can_protocol.secoc.status import AuthStatus
from can_protocol.secoc.store import FreshnessState, save_state
from hil_bench.trace.frames import FLAG_FD, Trace

__all__ = ["TraceAuth", "auth_statuses", "recorded_trip", "replay_node"]


class TraceAuth:
    """Per frame its status (``statuses``), the counts, and whether the trace's syncs
    verify under the key (``key_matches``: False when every sync failed its MAC)."""

    def __init__(self, statuses: list[str], syncs_ok: int, syncs_bad: int) -> None:
        self.statuses = statuses
        self.counts = Counter(s for s in statuses if s)
        self.syncs_ok, self.syncs_bad = syncs_ok, syncs_bad

    @property
    def key_matches(self) -> bool:
        return not (self.syncs_bad and not self.syncs_ok)

    def summary(self) -> str:
        """One line: the counts, and what a key mismatch means."""
        parts = ", ".join(f"{k} {v}" for k, v in sorted(self.counts.items()))
        line = f"authentication: {parts or 'no frames'}"
        if not self.syncs_ok and not self.syncs_bad:
            line += " (no freshness sync in the trace: its frames cannot be verified)"
        elif not self.key_matches:
            line += (f"; every freshness sync ({self.syncs_bad}) fails its MAC: the trace "
                     "was recorded under another key")
        return line


def auth_statuses(trace: Trace, keys: KeyRing, bus: cp.BusConfig | None = None) -> TraceAuth:
    """Verify every frame of ``trace`` under ``keys`` (module docstring). ``bus``: node
    ids and variant (default: the contract's, CAN FD when the trace has FD frames)."""
    if bus is None:
        bus = cp.BusConfig(fd=bool((trace.flags & FLAG_FD).any()) if len(trace) else False)
    table = contract_table(bus)
    unauthenticated_by_design = {fid for fid, s in table.items() if s.scheme is Scheme.NONE}
    statuses = [""] * len(trace)
    pending: dict[str, list[int]] = {}
    syncs_ok = syncs_bad = 0
    with tempfile.TemporaryDirectory(prefix="trace-auth-") as tmp:
        monitor = SecureNode((), bus, keys, Path(tmp), create=True)
        sync_ids, window_ids = monitor.frame_ids("sync"), monitor.frame_ids("window_auth")
        message = trace.message
        for i in range(len(trace)):
            msg = message(i)
            fid = msg.arbitration_id
            monitor.admit(msg)
            status, sender = monitor.last_status, monitor.last_sender
            if status is None:
                continue
            if fid in sync_ids:
                if status is AuthStatus.OK:
                    syncs_ok += 1
                elif status is AuthStatus.BAD_MAC:
                    syncs_bad += 1
            if status is AuthStatus.PENDING:
                pending.setdefault(sender, []).append(i)
                statuses[i] = "pending"
                continue
            if fid in window_ids:
                for row in pending.pop(sender, []):
                    statuses[row] = status.value
            statuses[i] = ("unauthenticated" if fid in unauthenticated_by_design
                           else status.value)
        monitor.drain()
    return TraceAuth(statuses, syncs_ok, syncs_bad)


def recorded_trip(trace: Trace, role: str = "Controller",
                  bus: cp.BusConfig | None = None) -> int | None:
    """The trip of ``role``'s first freshness sync in ``trace`` (None: no sync of it)."""
    bus = bus or cp.BusConfig()
    fid = auth_frame_id("FreshnessSync", role_nodes(bus)[role])
    rows = np.flatnonzero(trace.arbitration_id == fid)
    if not rows.size:
        return None
    data = trace.data[rows[0]]
    return int(data[1]) | int(data[2]) << 8 | int(data[3]) << 16


def replay_node(trace: Trace, keys: KeyRing, folder: str | Path
                ) -> Callable[[cp.BusConfig | None], SecureNode]:
    """The secure node a replayed controller runs with: the key, and fresh freshness files
    in ``folder`` whose next trip is the recorded controller's first, so that what the
    replayed controller sends (MACs included) can be compared bit for bit."""
    folder = Path(folder)

    def make(bus: cp.BusConfig | None) -> SecureNode:
        bus = bus or cp.BusConfig(fd=bool((trace.flags & FLAG_FD).any()))
        trip = recorded_trip(trace, bus=bus)
        folder.mkdir(mode=0o700, parents=True, exist_ok=True)
        for old in folder.glob("*.json"):
            old.unlink()
        if trip:
            save_state(folder / "Controller.json", FreshnessState(own_trip=trip - 1))
        return SecureNode(["Controller"], bus, keys, folder, create=True)

    return make
