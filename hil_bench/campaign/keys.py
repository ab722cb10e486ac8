"""Input keys of a campaign: their grammar and how one sets a value in a scenario mapping.

A plain key names one value of the base scenario's TOML tables, ``table.key`` or
``table.key[i]`` for one element of a list (``plant.params.mp``, ``initial.q[0]``). The
derived keys (:data:`DERIVED_KEYS`) are not table entries: the floor slope and its
direction become an external torque, ``fault`` an injected emulator fault
(:mod:`hil_bench.campaign.apply`). The spec checks its keys with :func:`check_key` at load;
a draw sets them with :func:`set_key`.
"""

from __future__ import annotations

import copy
import re
from typing import Any

from firmware_py.config.typed import ConfigError
from hil_bench.scenario import scenario_from_mapping

__all__ = ["DERIVED_KEYS", "NO_FAULT", "is_plain_key", "check_key", "set_key"]

DERIVED_KEYS: tuple[str, ...] = ("floor.slope_deg", "floor.slope_dir_deg", "fault")
#: the value of the ``fault`` input that injects nothing
NO_FAULT = "none"

_KEY = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)+(\[\d+\])?$")
_INDEX = re.compile(r"^(.*)\[(\d+)\]$")


def is_plain_key(key: str) -> bool:
    """Whether ``key`` has the form ``table.key`` or ``table.key[i]``."""
    return _KEY.match(key) is not None


def _locate(raw: dict[str, Any], key: str) -> tuple[dict[str, Any], str, int | None]:
    """(table, leaf, index) of ``key`` in ``raw``, creating tables the base leaves out (the
    scenario's own validation then judges the key)."""
    m = _INDEX.match(key)
    path, index = (m.group(1), int(m.group(2))) if m else (key, None)
    *tables, leaf = path.split(".")
    target = raw
    for t in tables:
        nxt = target.setdefault(t, {})
        if not isinstance(nxt, dict):
            raise ConfigError(f"{key!r}: {t} is not a table in the base scenario")
        target = nxt
    return target, leaf, index


def set_key(raw: dict[str, Any], key: str, value: float | str) -> None:
    """Set the plain ``key`` of the scenario mapping ``raw`` to ``value`` in place (a
    number as a float)."""
    target, leaf, index = _locate(raw, key)
    value = value if isinstance(value, str) else float(value)
    if index is None:
        target[leaf] = value
    else:
        target[leaf] = list(target[leaf])
        target[leaf][index] = value


def check_key(raw: dict[str, Any], key: str, value: float | str) -> None:
    """Raise :class:`ConfigError` unless setting ``key`` to ``value`` gives a valid scenario
    (an element ``[i]`` must exist in the base; a plain key may be one it leaves out)."""
    raw = copy.deepcopy(raw)
    target, leaf, index = _locate(raw, key)
    if index is not None:
        current = target.get(leaf)
        if not isinstance(current, list) or index >= len(current):
            raise ConfigError(f"{key!r}: the base scenario's {leaf} has no element {index}")
    set_key(raw, key, value)
    scenario_from_mapping(raw)
