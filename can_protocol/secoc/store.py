"""The persisted freshness state of a node: its own trip and the trips it accepted.

A node increments its trip and writes this file before it uses the trip, and writes
the trip of every sync it accepts, so that after a restart it neither reuses a
freshness value nor accepts a sync (and with it the frames) of a trip it has seen: a
recording made yesterday cannot be replayed today. The file is written atomically (a
temporary file in the same folder, fsync, rename, fsync of the folder) with mode 0600;
a missing file is an error unless the node is being set up (``create=True``), because
a node that forgot its state would accept an old trip again.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from can_protocol.secoc.private_file import write_private

__all__ = ["FORMAT", "FreshnessState", "FreshnessStateError", "load_state", "save_state"]

FORMAT = "sphere-secoc-freshness/1"


class FreshnessStateError(ValueError):
    """A freshness file that cannot be used; the message names the file."""


@dataclass
class FreshnessState:
    """``own_trip``: the last trip this node started; ``accepted``: per sending node id,
    the last trip accepted from it."""

    own_trip: int = 0
    accepted: dict[int, int] = field(default_factory=dict)


def load_state(path: str | Path, create: bool = False) -> FreshnessState:
    """Read the state; a missing file gives a fresh state only with ``create``."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        if create:
            return FreshnessState()
        raise FreshnessStateError(f"{path}: freshness state missing (a node that lost it "
                                  "would accept old trips; set it up again)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise FreshnessStateError(f"{path}: freshness state cannot be read ({exc})") from None
    try:
        data = json.loads(text)
        if data.get("format") != FORMAT:
            raise ValueError
        own = int(data["own_trip"])
        accepted = {int(k): int(v) for k, v in data["accepted"].items()}
    except (ValueError, KeyError, TypeError, AttributeError):
        raise FreshnessStateError(f"{path}: not a freshness state file") from None
    if own < 0 or any(v < 0 for v in accepted.values()):
        raise FreshnessStateError(f"{path}: negative trip counter")
    return FreshnessState(own, accepted)


def save_state(path: str | Path, state: FreshnessState) -> None:
    """Write the state atomically (it is either the old or the new file after a crash)."""
    body = json.dumps({"format": FORMAT, "own_trip": state.own_trip,
                       "accepted": {str(k): v for k, v in sorted(state.accepted.items())}})
    write_private(path, body + "\n")
