"""Operator commands from the console: the frames of ``firmware-py command``.

:class:`CommandPort` sends through :func:`firmware_py.runtime.operator.send_command`
(the same E2E frames and the same alive-counter state file) and tells the model, which
then shows the command as confirmed once a controller status frame carries the
expected state.
"""

from __future__ import annotations

import threading
from pathlib import Path

import can

import can_protocol as cp
from can_protocol.secoc.node import SecureNode
from firmware_py.monitor.listener import ModelListener
from firmware_py.runtime.operator import COMMANDS, send_command

__all__ = ["CommandPort"]


class CommandPort:
    """Sends operator commands on ``bus`` and records them in the listener's model."""

    def __init__(self, bus: can.BusABC, listener: ModelListener,
                 config: cp.BusConfig | None = None, state_file: Path | None = None,
                 auth: SecureNode | None = None) -> None:
        self.bus = bus
        #: the console's secure node on an authenticated bus (``--key``), or None
        self.auth = auth
        self.listener = listener
        self.config = config
        self.state_file = state_file
        # the E-stop key sends from the terminal's input thread, the other keys from the
        # event loop: one at a time, so the alive counters stay in sequence
        self._lock = threading.Lock()
        #: (command, listener clock when ``bus.send`` returned: the frame is on the bus)
        self.log: list[tuple[str, float]] = []

    def send(self, command: str) -> can.Message:
        """Put ``command`` (arm, disarm, clear, release, estop) on the bus; return it."""
        if command not in COMMANDS:
            raise ValueError(f"command {command!r} is not one of {sorted(COMMANDS)}")
        with self._lock:
            msg = send_command(self.bus, command, self.config, self.state_file, self.auth)
            self.log.append((command, self.listener.clock()))
        self.listener.command_sent(command)
        return msg
