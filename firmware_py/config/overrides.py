"""``KEY=VALUE`` overrides of a scenario file (``hil-bench replay --set law.gains.k=20``).

An override is applied to the parsed TOML tables *before* the configuration is built,
so that it goes through exactly the checks of the file itself: an unknown key, a word
where a number belongs, ``inf`` or ``nan`` are refused with the key, as in the file.
The value is read as a TOML value (``20``, ``1.5e-3``, ``true``, ``[1, 2]``,
``"text"``); a bare word that is no TOML value is a string (``kind=hoop_backstepping``).
"""

from __future__ import annotations

import copy
import tomllib
from collections.abc import Iterable, Mapping
from typing import Any

from firmware_py.config.typed import ConfigError

__all__ = ["parse_override", "override_mapping"]


def parse_override(assignment: str) -> tuple[str, Any]:
    """``"law.gains.k=20"`` -> ``("law.gains.k", 20)``; :class:`ConfigError` if it is not
    ``KEY=VALUE``."""
    key, sep, text = assignment.partition("=")
    key = key.strip()
    if not sep or not key or any(not part for part in key.split(".")):
        raise ConfigError(f"override {assignment!r} is not KEY=VALUE (e.g. law.gains.k=20)")
    try:
        value = tomllib.loads(f"v = {text.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = text.strip()  # a bare word is a string, e.g. kind=hoop_backstepping
    return key, value


def override_mapping(raw: Mapping[str, Any], assignments: Iterable[str]) -> dict[str, Any]:
    """A copy of the parsed scenario ``raw`` with the ``KEY=VALUE`` overrides set, in
    order (a missing table along the key is added; a key that runs through a value that
    is not a table is a :class:`ConfigError`)."""
    out = copy.deepcopy(dict(raw))
    for assignment in assignments:
        key, value = parse_override(assignment)
        *tables, last = key.split(".")
        node: Any = out
        for depth, name in enumerate(tables):
            nxt = node.setdefault(name, {})
            if not isinstance(nxt, dict):
                where = ".".join(tables[:depth + 1])
                raise ConfigError(f"{key}: cannot set it, {where} is a value "
                                  f"({nxt!r}), not a table")
            node = nxt
        node[last] = value
    return out
