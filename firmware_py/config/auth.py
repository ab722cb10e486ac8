"""The ``[auth]`` table: authenticated frames on the bus (docs/protocol.md, "Authentication").

Off unless ``enabled``. ``key_file``: the key file (``firmware-py keys generate``; mode
0600, a node refuses to start when it is missing, unreadable or readable by others);
``state_dir``: the folder of the node's freshness files (default: ``<key_file>.fresh``
beside the key), which a node needs to start; ``create_state``: set the freshness files
up from nothing (a node's first start, or a throwaway bench). Every node of one bus
(controller, emulator, operator tools) reads the same table.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from firmware_py.config.typed import require

__all__ = ["AuthConfig"]


@dataclass(frozen=True)
class AuthConfig:
    """``[auth]``: enabled, key_file, state_dir, create_state (module docstring)."""

    enabled: bool = False
    key_file: str = ""
    state_dir: str = ""
    create_state: bool = False

    def __post_init__(self) -> None:
        require(not self.enabled or bool(self.key_file), "key_file",
                "authentication is enabled: name the key file "
                "(firmware-py keys generate --out FILE)")

    @property
    def state_path(self) -> Path:
        """The folder of the freshness files."""
        return Path(self.state_dir) if self.state_dir else Path(self.key_file + ".fresh")
