"""The package's public names, imported on first use (can_protocol/__init__.py, PEP 562):
the three lists of them agree, each resolves to its module's object, and the light parts
import without the generated codecs."""

from __future__ import annotations

import ast
import importlib
import subprocess
import sys
from pathlib import Path

import pytest

import can_protocol as cp


def test_every_public_name_resolves_to_its_modules_object() -> None:
    assert set(cp.__all__) == set(cp._LOCATION)
    for name in cp.__all__:
        assert getattr(cp, name) is getattr(importlib.import_module(cp._LOCATION[name]), name)
    assert set(cp.__all__) <= set(dir(cp))


def test_the_type_checking_imports_are_the_same_names_from_the_same_modules() -> None:
    tree = ast.parse(Path(cp.__file__).read_text())
    block = next(node for node in tree.body if isinstance(node, ast.If)
                 and getattr(node.test, "id", None) == "TYPE_CHECKING")
    imported = {alias.name: node.module for node in block.body
                if isinstance(node, ast.ImportFrom) for alias in node.names}
    assert imported == cp._LOCATION


def test_an_unknown_name_is_an_attribute_error() -> None:
    with pytest.raises(AttributeError, match="no_such_name"):
        cp.no_such_name  # noqa: B018


def test_the_shell_and_the_frame_times_import_without_the_codecs() -> None:
    probe = ("import sys, can_protocol.shell, can_protocol.recording, can_protocol.budget\n"
             "print('can_protocol.codecs' in sys.modules)\n"
             "import can_protocol as cp; cp.busload()\n"
             "print('can_protocol.codecs' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         check=True, timeout=120).stdout.split()
    assert out == ["False", "True"]
