"""Fixtures of the edge tables; at the end of a session, how many commands and cases the
tables tried."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.edges import harness, harness_bench


@pytest.fixture
def bad_files(tmp_path: Path) -> Path:
    """``tmp_path`` with the table's wrong inputs in it (tests.edges.harness)."""
    return harness.make_bad_files(tmp_path)


def pytest_terminal_summary(terminalreporter) -> None:
    if harness.TRIED:
        runs = ", ".join(f"{program}: {n} cases"
                         for program, n in sorted(harness.TRIED.items()))
        terminalreporter.write_line(f"edge tables: {runs} run")
    if harness_bench.TRIED:
        commands = {tuple(w for w in c.cmd[:3] if not w.startswith("-") and "." not in w
                          and "/" not in w) for c in harness_bench.TRIED}
        terminalreporter.write_line(f"edge cases: {len(harness_bench.TRIED)} hil-bench "
                                    f"cases tried over {len(commands)} commands")
