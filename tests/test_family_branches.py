"""No code branches on a drive family's kind outside the family's own folders.

A family is its registry entry (:mod:`can_protocol.families`) and its folders
(``firmware_py/drives/<name>/``, ``hil_bench/emulator/<name>/``; docs/drives.md, "Adding a
drive family"). Everywhere else the code asks the family's parts, never which family it
has: a comparison of a family's kind or name (``drives.kind``, ``adapter.family``,
``drives_family`` or a variable ``kind`` / ``family``) with a family's name is found on the
source here, as tests/test_architecture.py finds the layers' imports. And a family calls
on its host only the host's interface: ``DriveHost`` on the controller's side,
``EmulatorHost`` on the emulator's.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from can_protocol import families

ROOT = Path(__file__).resolve().parents[1]
NAMES = frozenset(families.BUILTIN)
#: where a family's own code lives (and the registry and the emulator's drives contract)
ALLOWED = ("firmware_py/drives/", "can_protocol/families.py", "hil_bench/emulator/drives.py",
           *(f"hil_bench/emulator/{name}/" for name in NAMES))


def _is_family_value(node: ast.expr) -> bool:
    if isinstance(node, ast.Name):
        return node.id in ("kind", "family", "drives_family")
    if isinstance(node, ast.Attribute):
        if node.attr in ("family", "drives_family"):
            return True
        return node.attr == "kind" and "drive" in ast.unparse(node.value).lower()
    return False


def _names(node: ast.expr) -> set[str]:
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return {node.value}
    if isinstance(node, ast.Tuple | ast.List | ast.Set):
        return set().union(*(_names(e) for e in node.elts)) if node.elts else set()
    return set()


def family_branches(source: str) -> list[str]:
    """The comparisons in ``source`` of a family's kind or name with a family's name."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Compare):
            operands = [node.left, *node.comparators]
            if any(_is_family_value(op) for op in operands) and \
                    NAMES & set().union(*(_names(op) for op in operands)):
                found.append(f"line {node.lineno}: {ast.unparse(node)}")
    return found


def _sources() -> list[Path]:
    out = []
    for package in ("can_protocol", "firmware_py", "hil_bench"):
        for path in sorted((ROOT / package).rglob("*.py")):
            rel = path.relative_to(ROOT).as_posix()
            if not rel.startswith(ALLOWED):
                out.append(path)
    return out


@pytest.mark.parametrize("path", _sources(), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_branch_on_a_drive_family_outside_its_folders(path: Path) -> None:
    assert family_branches(path.read_text()) == []


@pytest.mark.parametrize("source", [
    'if drives.kind == "odrive": pass',
    'x = scenario.drives.kind != "sphere"',
    'if self.adapter.family in ("moteus", "odrive"): pass',
    'if s.drives_family == "moteus": pass',
    'kind = d.kind\nif kind == "moteus": pass',
])
def test_the_check_finds_a_branch(source: str) -> None:
    assert family_branches(source)


def test_the_check_leaves_other_kinds_alone() -> None:
    assert family_branches('if ref.kind == "lemniscate": pass\nif f.kind == "drv_fault": pass'
                           '\nif drives.kind != kind: pass') == []


def _host_calls(source: str) -> set[str]:
    """The attributes read on ``host`` / ``self.host`` in ``source``."""
    out = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Attribute):
            v = node.value
            if (isinstance(v, ast.Name) and v.id == "host") or (
                    isinstance(v, ast.Attribute) and v.attr == "host"
                    and isinstance(v.value, ast.Name) and v.value.id == "self"):
                out.add(node.attr)
    return out


def _protocol_members(cls: type) -> set[str]:
    return {n for n in vars(cls) if not n.startswith("_")}


@pytest.mark.parametrize("path", sorted((ROOT / "firmware_py" / "drives").rglob("*.py")),
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_a_family_calls_only_the_controller_host_interface(path: Path) -> None:
    from firmware_py.drives.base import DriveHost
    assert _host_calls(path.read_text()) <= _protocol_members(DriveHost)


@pytest.mark.parametrize(
    "path", sorted([ROOT / "hil_bench" / "emulator" / "drives.py"]
                   + [p for name in NAMES for p in (ROOT / "hil_bench" / "emulator" / name)
                      .rglob("*.py")]), ids=lambda p: str(p.relative_to(ROOT)))
def test_emulated_drives_call_only_the_emulator_host_interface(path: Path) -> None:
    from hil_bench.emulator.drives import EmulatorHost
    assert _host_calls(path.read_text()) <= _protocol_members(EmulatorHost)


def test_the_host_check_sees_a_call_outside_the_interface() -> None:
    assert _host_calls("self.host.sup.last_seen['x'] = 1\nhost.tx.send(m)") == {"sup", "tx"}
