"""Law registry: ``[law] kind`` -> law module (imported lazily, python-can ``BACKENDS`` style),
and the checks of a configuration that need the law.

A law module defines ``SYSTEM`` ("hoop" | "ball"), ``Gains`` (frozen dataclass built from
``[law.gains]``) and ``make_law(config: ControllerConfig, dt: float)``.

Reading a scenario file (firmware_py.config) leaves ``[law.gains]`` as the file's mapping;
:func:`check_config` types it with the law's ``Gains``, checks the kind against the system
and a learnt frequency against the basis, and plans a path reference, so that each of these
is a :class:`ConfigError` at load. :func:`load_controller_config` and
:func:`controller_config_from_mapping` are the reading and these checks together: what
every caller that builds a law loads its configuration with.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from types import ModuleType
from typing import Any, TypeVar

from firmware_py.config.controller import (
    ControllerConfig,
    errors_named,
    parse_controller_config,
    read_controller_config,
)
from firmware_py.config.law import LawConfig
from firmware_py.config.reference import PATH_KINDS
from firmware_py.config.typed import ConfigError, build, require
from firmware_py.control.paths import path_from_config

__all__ = ["KINDS", "FREQUENCY_KINDS", "INTEGRAL_KINDS", "available", "gains_class",
           "make_law", "law_module", "check_law", "check_config", "load_controller_config",
           "controller_config_from_mapping"]

C = TypeVar("C")

# kind -> (module, system)
KINDS: dict[str, tuple[str, str]] = {
    "hoop_paper": ("firmware_py.control.hoop_paper", "hoop"),
    "hoop_robot": ("firmware_py.control.hoop_robot", "hoop"),
    "ball_paper": ("firmware_py.control.ball_paper", "ball"),
    "ball_robot": ("firmware_py.control.ball_robot", "ball"),
}

# laws whose basis can follow the frequency estimator (firmware_py.control.frequency)
FREQUENCY_KINDS: tuple[str, ...] = ("hoop_robot", "ball_robot")
# of those, the laws whose whole Fourier basis follows the estimate (hoop_robot); the others
# (ball_robot) add a learnt pair to a basis of any kind
FREQUENCY_FOURIER_KINDS: tuple[str, ...] = ("hoop_robot",)

# laws with integral action on the tracking errors (``[law] integral = true``), with or
# without adaptation
INTEGRAL_KINDS: tuple[str, ...] = ("ball_robot",)


def available(kind: str) -> bool:
    """Whether the module of ``kind`` exists (without importing it)."""
    if kind not in KINDS:
        return False
    return importlib.util.find_spec(KINDS[kind][0]) is not None


def law_module(kind: str) -> ModuleType:
    """Import the module of law ``kind``; ``KeyError`` / ``ImportError`` when unknown / absent."""
    if kind not in KINDS:
        raise KeyError(f"unknown law kind {kind!r} (known: {sorted(KINDS)})")
    return importlib.import_module(KINDS[kind][0])


def gains_class(kind: str) -> type:
    """The ``Gains`` dataclass of law ``kind``."""
    return law_module(kind).Gains


def make_law(config: ControllerConfig, dt: float) -> Any:
    """Build the law selected by ``config.law.kind`` for a sampling period ``dt`` [s]."""
    return law_module(config.law.kind).make_law(config, dt)


def check_law(law: LawConfig, system: str, where: str = "law") -> LawConfig:
    """``law`` with its ``[law.gains]`` mapping typed by the law's ``Gains``, after checking
    that the kind is known and of ``system`` and that a learnt frequency has a Fourier
    basis whose fundamental it can reach, and that integral action is asked of a law that
    has it (with ``adaptive = false`` the non-adaptive baseline, with ``adaptive = true`` on
    top of the FAT terms). A kind whose module is missing keeps the mapping: :func:`make_law`
    reports it."""
    if law.kind not in KINDS:
        raise ConfigError(f"{where}.kind: {law.kind!r} is not one of {sorted(KINDS)}")
    law_system = KINDS[law.kind][1]
    require(law_system == system, f"{where}.kind",
            f"{law.kind!r} is a {law_system} law, the scenario's system is {system!r}")
    if law.integral:
        require(law.kind in INTEGRAL_KINDS, f"{where}.integral",
                f"integral action is implemented for {list(INTEGRAL_KINDS)}, not {law.kind!r}")
    if law.frequency.enabled:
        require(law.kind in FREQUENCY_KINDS, f"{where}.frequency.enabled",
                f"a learnt frequency is implemented for {list(FREQUENCY_KINDS)}, not {law.kind!r}")
    if law.frequency.enabled and law.kind in FREQUENCY_FOURIER_KINDS:
        require(law.basis.kind == "fourier", f"{where}.frequency.enabled",
                f"a learnt frequency needs [law.basis] kind = 'fourier', got {law.basis.kind!r}")
        w_fix = 2.0 * math.pi / law.basis.param
        fq = law.frequency
        require(fq.w_min <= w_fix <= fq.w_max, f"{where}.basis.window_s",
                f"its fundamental {w_fix:.6g} rad/s is outside [law.frequency] "
                f"[w_min, w_max] = [{fq.w_min:g}, {fq.w_max:g}]")
    if not isinstance(law.gains, Mapping):
        return law          # typed already
    if not available(law.kind):
        return law
    return dataclasses.replace(law, gains=build(gains_class(law.kind), law.gains,
                                                f"{where}.gains"))


def check_config(cfg: C) -> C:
    """The law's checks of a built composite (:class:`ControllerConfig` or the bench's
    scenario, with ``scenario``, ``model``, ``reference`` and ``law``): :func:`check_law`,
    then a path reference planned once (firmware_py.control.paths), so that an infeasible
    path or a malformed path file is a :class:`ConfigError` here, not at the first control
    step. Returns the composite with the typed law."""
    law = check_law(cfg.law, cfg.scenario.system)
    cfg = dataclasses.replace(cfg, law=law)
    ref = cfg.reference
    if ref.kind in PATH_KINDS:
        require(law.kind == "ball_robot", "reference.kind",
                f"{ref.kind!r} is a path of the ball_robot law, not of {law.kind!r}")
        path_from_config(ref, cfg.model, law.gains)
    return cfg


def controller_config_from_mapping(raw: Mapping[str, Any], base_dir: Path | None = None
                                   ) -> ControllerConfig:
    """:class:`ControllerConfig` from an already parsed scenario mapping, every table
    checked (firmware_py.config.controller.parse_controller_config, then
    :func:`check_config`; ``base_dir``: the folder a relative ``[reference] file`` is read
    from, None = the working directory)."""
    return check_config(parse_controller_config(raw, base_dir))


def load_controller_config(path: str | Path, overrides: Iterable[str] = ()
                           ) -> ControllerConfig:
    """Read a scenario TOML file with its ``KEY=VALUE`` ``overrides``
    (firmware_py.config.controller.read_controller_config) and check it against its law
    (:func:`check_config`). Errors (:class:`ConfigError`) name the file (and the
    overrides) and the bad ``table.key`` with its value."""
    overrides = list(overrides)
    cfg = read_controller_config(path, overrides)
    with errors_named(path, overrides):
        return check_config(cfg)
