"""Reading a configuration loads no law: ``firmware_py/config`` imports nothing of
``firmware_py/control``, and the law's checks are the registry's, run by its loader."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

from firmware_py.config.controller import read_controller_config
from firmware_py.config.typed import ConfigError
from firmware_py.control.registry import load_controller_config
from hil_bench.scenario import scenario_path

ROOT = Path(__file__).resolve().parents[2]


def _imported(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


@pytest.mark.parametrize("path", sorted((ROOT / "firmware_py" / "config").glob("*.py")),
                         ids=lambda p: p.name)
def test_config_imports_nothing_of_control(path: Path) -> None:
    bad = {n for n in _imported(path) if n.startswith("firmware_py.control")}
    assert not bad, f"{path} imports {bad}"


def test_reading_a_file_loads_no_law_module_and_no_numba() -> None:
    code = ("import sys\n"
            "from firmware_py.config.controller import read_controller_config\n"
            f"cfg = read_controller_config({str(scenario_path('hil_demo'))!r})\n"
            "assert isinstance(cfg.law.gains, dict), cfg.law.gains\n"
            "print(sorted(m for m in sys.modules if m.startswith('firmware_py.control')"
            " or m == 'numba'))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


def test_the_registry_loader_types_the_gains_and_runs_the_law_checks() -> None:
    path = scenario_path("hil_demo")
    raw = read_controller_config(path)
    cfg = load_controller_config(path)
    assert isinstance(raw.law.gains, dict) and raw.law.gains
    assert type(cfg.law.gains).__name__ == "Gains"
    assert cfg.law.gains.kp == raw.law.gains.get("kp", cfg.law.gains.kp)
    with pytest.raises(ConfigError, match=r"hil_demo.toml \(with --set law.gains.nope=1\): "
                                          r"law.gains.nope"):
        load_controller_config(path, ["law.gains.nope=1"])
    with pytest.raises(ConfigError, match="law.kind: 'hoop_robot' is a hoop law"):
        load_controller_config(path, ["law.kind='hoop_robot'"])
