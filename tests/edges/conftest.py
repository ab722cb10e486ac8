"""Fixtures of the edge tables; at the end of a session, how many cases ran."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.edges.harness import TRIED, make_bad_files


@pytest.fixture
def bad_files(tmp_path: Path) -> Path:
    """``tmp_path`` with the table's wrong inputs in it (tests.edges.harness)."""
    return make_bad_files(tmp_path)


def pytest_terminal_summary(terminalreporter) -> None:
    if TRIED:
        runs = ", ".join(f"{program}: {n} cases" for program, n in sorted(TRIED.items()))
        terminalreporter.write_line(f"edge tables: {runs} run")
