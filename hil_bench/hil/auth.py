"""The secure nodes of a HIL run: from the scenario's ``[auth]`` table, or a throwaway key.

A run in one process plays every node: the controller (``Controller``) and the bench's
roles (:attr:`EmulatorCore.AUTH_ROLES`), each with its freshness files in the state
folder. :func:`throwaway_auth` writes a new key (mode 0600) and empty freshness files into
a run's output folder: what ``hil-bench demo`` runs on, so that one command still runs
the authenticated demo on a fresh machine.
"""

from __future__ import annotations

from pathlib import Path

import can_protocol as cp
from can_protocol.secoc.keys import generate_key_file
from can_protocol.secoc.node import SecureNode, open_secure_node
from firmware_py.config.auth import AuthConfig
from hil_bench.emulator.core import EmulatorCore

__all__ = ["HilAuth", "hil_auth", "throwaway_auth"]


class HilAuth:
    """The key file and freshness folder of a HIL run's nodes."""

    def __init__(self, config: AuthConfig) -> None:
        self.config = config

    def controller(self, bus: cp.BusConfig) -> SecureNode:
        """The controller's node."""
        return open_secure_node(["Controller"], bus, self.config.key_file,
                                self.config.state_path, create=self.config.create_state)

    def bench(self, bus: cp.BusConfig) -> SecureNode:
        """The bench's node (motor controllers, IMU, localizer, bench)."""
        return open_secure_node(EmulatorCore.AUTH_ROLES, bus, self.config.key_file,
                                self.config.state_path, create=self.config.create_state)


def throwaway_auth(folder: str | Path) -> AuthConfig:
    """A new key file (``<folder>/bus-key.json``, mode 0600) and a fresh freshness
    folder (``<folder>/freshness``) for one run; the ``[auth]`` table naming them."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    key_file = folder / "bus-key.json"
    if key_file.exists():
        key_file.unlink()
    generate_key_file(key_file)
    state = folder / "freshness"
    for old in state.glob("*.json") if state.is_dir() else ():
        old.unlink()
    return AuthConfig(enabled=True, key_file=str(key_file), state_dir=str(state),
                      create_state=True)


def hil_auth(config: AuthConfig | None) -> HilAuth | None:
    """The run's authentication (None when ``[auth]`` is absent or off)."""
    if config is None or not config.enabled:
        return None
    return HilAuth(config)
