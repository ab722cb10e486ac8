"""Build the controller core that a replay feeds, from a scenario file plus overrides.

``--set law.gains.k=20`` style overrides change one key of the scenario file before its
configuration is built (:mod:`firmware_py.config.overrides`: the value is read as a TOML
value and checked like the file's), so a recorded run can be replayed against a changed
gain to see where and how the commands would have differed. :func:`apply_override`
changes one field of an already built frozen configuration.
"""

from __future__ import annotations

import dataclasses
import importlib
import os
from collections.abc import Callable, Iterable
from typing import Any

from firmware_py.config.overrides import parse_override
from hil_bench.trace.replay import CoreLike

__all__ = ["apply_override", "apply_overrides", "load_core_factory", "CoreUnavailable"]


class CoreUnavailable(ImportError):
    """The controller core or its configuration loader cannot be imported."""


def apply_override(config: Any, path: str, value: Any) -> Any:
    """Return ``config`` with the field at dotted ``path`` replaced by ``value``.

    Raises
    ------
    KeyError
        A component of ``path`` is not a field (the message names it).
    """
    head, _, rest = path.partition(".")
    if not dataclasses.is_dataclass(config):
        raise KeyError(f"cannot set {path!r}: {type(config).__name__} is not a config table")
    names = {f.name for f in dataclasses.fields(config)}
    if head not in names:
        raise KeyError(f"{type(config).__name__} has no field {head!r} "
                       f"(fields: {', '.join(sorted(names))})")
    current = getattr(config, head)
    if rest:
        new = apply_override(current, rest, value)
    elif isinstance(current, tuple) and isinstance(value, list):
        new = tuple(value)
    elif isinstance(current, float) and isinstance(value, int) and not isinstance(value, bool):
        new = float(value)
    else:
        new = value
    return dataclasses.replace(config, **{head: new})


def apply_overrides(config: Any, assignments: Iterable[str]) -> Any:
    """Apply ``KEY=VALUE`` overrides in order (see :func:`apply_override`) to a built
    configuration; a scenario file's overrides go through its checks instead
    (:func:`load_core_factory`)."""
    for assignment in assignments:
        config = apply_override(config, *parse_override(assignment))
    return config


def load_core_factory(config_path: str | os.PathLike[str],
                      overrides: Iterable[str] = (),
                      auth: Callable[[Any], Any] | None = None) -> Callable[[], CoreLike]:
    """A function that builds a fresh ``ControllerCore`` for the scenario file.

    The configuration is loaded (and overridden) once; every call makes a new core.
    ``auth(bus)``: the secure node of a replay of an authenticated trace (its key), or
    None.

    Raises
    ------
    CoreUnavailable
        ``firmware_py.runtime.core`` or the configuration loader is missing.
    """
    try:
        loader = importlib.import_module("firmware_py.control.registry")
        core_module = importlib.import_module("firmware_py.runtime.core")
    except ImportError as exc:
        raise CoreUnavailable(f"the controller core cannot be imported: {exc}") from exc
    # the overrides are set in the file's tables and checked with them (a bad value is a
    # ConfigError naming the key, as in the file)
    config = loader.load_controller_config(config_path, list(overrides))
    core_class = core_module.ControllerCore
    if auth is None:
        return lambda: core_class(config)
    bus = getattr(config, "bus", None)
    return lambda: core_class(config, auth=auth(bus))
