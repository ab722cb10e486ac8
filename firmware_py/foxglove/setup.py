"""What the conversion takes from a configuration file: node ids, drives, drawn sizes."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

import can_protocol as cp
from firmware_py.foxglove.scene import Geometry

__all__ = ["Setup", "load_setup", "geometry_of"]


@dataclass(frozen=True)
class Setup:
    """Node ids (None: the defaults), the ``[drives]`` table (None: the contract's own
    motor controllers) and the drawn robot's sizes."""

    bus: cp.BusConfig | None = None
    drives: Any = None
    geometry: Geometry = field(default_factory=Geometry)


def geometry_of(model: Any) -> Geometry:
    """The drawn sizes of a model's parameters (shell radius ``R``, pendulum ``l``)."""
    default = Geometry()
    return Geometry(float(getattr(model, "R", default.radius)),
                    float(getattr(model, "l", default.pendulum_length)))


def load_setup(config_path: str | os.PathLike[str] | None) -> Setup:
    """The setup of a controller/scenario TOML file (None: the defaults).

    Raises
    ------
    ValueError
        The file is not a valid configuration (``ConfigError``).
    """
    if config_path is None:
        return Setup()
    from firmware_py.control.registry import load_controller_config

    config = load_controller_config(config_path)
    return Setup(getattr(config, "bus", None), getattr(config, "drives", None),
                 geometry_of(config.model))
