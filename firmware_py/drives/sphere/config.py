"""``[drives]`` of the native family: the kind alone (the node ids are ``[bus] motors``)."""

from __future__ import annotations

from firmware_py.config.drives import DrivesConfig

__all__ = ["CONFIG"]

CONFIG = DrivesConfig
