"""Shared fixtures of the authentication tests: a key file, MAC engines, node pairs."""

from __future__ import annotations

from pathlib import Path

import pytest

from can_protocol.secoc import FreshnessManager, MacEngine, generate_key_file, load_key_file


@pytest.fixture
def key_path(tmp_path: Path) -> Path:
    path = tmp_path / "bus.key"
    generate_key_file(path)
    return path


@pytest.fixture
def ring(key_path: Path):
    return load_key_file(key_path)


@pytest.fixture
def engine(ring) -> MacEngine:
    return MacEngine(ring.current)


def make_node(node: int, key_path: Path, folder: Path, create: bool = True) -> FreshnessManager:
    """A node's freshness manager with its state file in ``folder``."""
    return FreshnessManager(node, load_key_file(key_path), folder / f"node{node}.fresh",
                            create=create)
