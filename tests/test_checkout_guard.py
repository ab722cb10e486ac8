"""The session's guard (tests/conftest.py): the processes the tests start import this
checkout's packages, or the session does not start."""

from __future__ import annotations

import os
from pathlib import Path

from tests.conftest import CHECKOUT, PACKAGES, installed_packages


def test_the_processes_started_here_import_this_checkout() -> None:
    assert installed_packages() == dict.fromkeys(PACKAGES, CHECKOUT)


def test_another_tree_first_on_the_path_is_found(tmp_path: Path) -> None:
    other = tmp_path / "other"
    (other / "firmware_py").mkdir(parents=True)
    (other / "firmware_py" / "__init__.py").write_text("")
    path = os.pathsep.join(filter(None, (str(other), os.environ.get("PYTHONPATH"))))
    env = {**os.environ, "PYTHONPATH": path}
    found = installed_packages(env)
    assert found["firmware_py"] == other.resolve()
    assert found["hil_bench"] == CHECKOUT
