"""Prints how many commands and cases the edge tables tried."""

from __future__ import annotations

from tests.edges.harness_bench import TRIED


def pytest_terminal_summary(terminalreporter, exitstatus, config) -> None:  # noqa: ARG001
    if not TRIED:
        return
    commands = {tuple(w for w in c.cmd[:3] if not w.startswith("-") and "." not in w
                      and "/" not in w) for c in TRIED}
    terminalreporter.write_line(
        f"edge cases: {len(TRIED)} cases tried over {len(commands)} commands")
