"""The controller core's authenticated receive and send paths (docs/protocol.md,
"Authentication"): a thin layer between the bus's frames and the core's intake.

Received frames pass :meth:`can_protocol.secoc.node.SecureNode.admit` before the
contract's receiver sees them; the frames of a period pass ``protect`` and
``end_period`` after the core made them. What the node reports is acted on here:

* a stream authenticator (``AuthWindow``) that fails, from a node whose trip was
  accepted: its frames were already used, so it is a fault at once
  (``auth:window_<status>:<node>``, zero torque);
* any other refused frame (a command, a CAN FD frame, a cryptographic PDU or a sync with
  a bad MAC, stale or unauthenticated): dropped, and counted against the rejection
  limit (``[runtime] e2e_reject_limit`` within ``e2e_window_periods``), whose fault is
  ``auth:auth_<status>``;
* frames of a node before its first sync (start-up): dropped, counted, not held against
  it.

A bus-off (a failed send) starts new trips with the next frames, as a restart does.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any

import can

import can_protocol as cp
from can_protocol.secoc.contract import AUTH_FUNCTIONS
from can_protocol.secoc.node import (
    ROLES,
    SecureNode,
    auth_frame_id,
    contract_table,
    open_secure_node,
    role_nodes,
)
from can_protocol.secoc.status import AuthStatus

__all__ = ["ControllerAuth", "auth_receive_ids", "controller_node"]


def controller_node(config: Any) -> SecureNode | None:
    """The controller's secure node from the config's ``[auth]`` table (None when off).

    Raises ``KeyFileError`` / ``FreshnessStateError`` naming the file: a controller
    configured for authentication does not start without its key and freshness files.
    """
    auth = getattr(config, "auth", None)
    if auth is None or not auth.enabled:
        return None
    bus = getattr(config, "bus", None) or cp.BusConfig()
    return open_secure_node(["Controller"], bus, auth.key_file, auth.state_path,
                            create=auth.create_state)


def auth_receive_ids(bus: cp.BusConfig) -> list[int]:
    """The identifiers an authenticated controller must receive besides the ones it
    consumes: the other nodes' authentication frames and every frame a stream
    authenticator covers (a window's MAC is over all of them)."""
    nodes = role_nodes(bus)
    ids = [auth_frame_id(kind, nodes[r]) for r in ROLES if r != "Controller"
           for kind in AUTH_FUNCTIONS]
    ids += [fid for fid, spec in contract_table(bus).items() if spec.sender != "Controller"]
    return sorted(set(ids))

log = logging.getLogger("firmware_py.runtime.core")

_LOG_EVERY_S = 1.0


class ControllerAuth:
    """The controller's side of :class:`SecureNode` (module docstring).

    Parameters
    ----------
    node : the controller's secure node (role ``Controller``).
    rejected : ``rejected(why, now)``, the supervisor's rejection counter.
    fault : ``fault(reason, detail)``, the core's fault.
    """

    def __init__(self, node: SecureNode, rejected: Callable[[str, float], None],
                 fault: Callable[[str, int], None]) -> None:
        self.node = node
        self._rejected = rejected
        self._fault = fault
        self._restart = True           # the first frames out start this node's trip
        self._last_log = -1e9
        self.dropped_before_sync = 0

    def receive(self, handle: Callable[[can.Message, float], None]
                ) -> Callable[[can.Message, float], None]:
        """``handle`` (a router whose gate is the node: the admission is in its routes),
        then what the node reported acted on."""
        node = self.node

        def secured(msg: can.Message, now: float) -> None:
            handle(msg, now)
            if node.events:
                self.act(now)

        return secured

    def receive_all(self, handle_all: Callable[[list[can.Message], float], None]
                    ) -> Callable[[list[can.Message], float], None]:
        """``handle_all`` (as :meth:`receive`'s ``handle``) for a batch, then what the node
        reported acted on."""
        node = self.node

        def secured(msgs: list[can.Message], now: float) -> None:
            handle_all(msgs, now)
            if node.events:
                self.act(now)

        return secured

    def act(self, now: float) -> None:
        """Act on what the node reported since the last call."""
        for event in self.node.drain():
            if not event.synced and event.status is AuthStatus.UNAUTHENTICATED:
                self.dropped_before_sync += 1
                continue
            if event.message.startswith("AuthWindow_"):
                log.error("authentication: the window of %s failed (%s, %d frames used)",
                          event.sender, event.status.value, event.frames)
                self._fault(f"auth:window_{event.status.value}:{event.sender}", 0)
                continue
            if now - self._last_log >= _LOG_EVERY_S:
                self._last_log = now
                log.warning("authentication: %s from %s refused (%s)", event.message,
                            event.sender, event.status.value)
            self._rejected(f"auth_{event.status.value}", now)

    def bus_off(self) -> None:
        """A send failed: the next frames start new trips (a resynchronisation)."""
        self._restart = True

    def outgoing(self, frames: list[can.Message], now: float,
                 period_end: bool) -> list[can.Message]:
        """The frames to send for ``frames``: syncs first when a trip starts, secured,
        the authenticators when ``period_end`` closes a window."""
        node = self.node
        out = node.start(now) if self._restart else []
        self._restart = False
        # the core's frames were made for this send and are held by nobody else
        out += node.protect(frames, in_place=True)
        if period_end:
            out += node.end_period(now)
        return out
