"""Every ``can-protocol`` subcommand against bad arguments and output paths
(tests.edges.harness): one error line naming what was wrong, exit 2, no traceback,
nothing created."""

from __future__ import annotations

from pathlib import Path

import pytest

from can_protocol import cli
from tests.edges.harness import (
    Case,
    assert_clean_error,
    run_case,
    snapshot,
    subcommand_of,
    subcommand_parsers,
)


def cp(*args: str, why: str, exit: int = 2, creates: tuple[str, ...] = ()) -> Case:
    return Case(["can-protocol", *args], why, exit, creates)


CASES: list[Case] = [
    cp("dbc", "--controller", "999", why="node id out of range"),
    cp("dbc", "--motors", "1", "1", why="motor ids collide"),
    cp("dbc", "--motors", "2", why="one motor id"),
    cp("dbc", "--layout", "diagonal", why="unknown layout"),
    cp("dbc", "--odrive", "99", why="ODrive node id out of range"),
    cp("dbc", "--odrive", "-1", why="negative ODrive node id"),
    cp("dbc", "--odrive", "1", "1", why="the same ODrive node twice"),
    cp("dbc", "--odrive", "1", "--firmware", "0.4", why="unknown firmware line"),
    cp("dbc", "-o", "nodir/x.dbc", why="output into a missing folder"),
    cp("dbc", "-o", "notadir/x.dbc", why="output under a file"),
    cp("dbc", "-o", ".", why="output is a folder"),
    cp("dbc", "-o", "x.dbc", why="a good output file", exit=0, creates=("x.dbc",)),
    cp("ids", "--controller", "-1", why="negative node id"),
    cp("ids", "--imu", "999", why="node id out of range"),
    cp("ids", "--bench", "abc", why="node id not a number"),
    cp("ids", "--imu", "3", why="imu collides with a motor"),
    cp("busload", "--schedule", "race", why="unknown schedule"),
    cp("busload", "--rate", "fast", why="rate not a number"),
    cp("busload", "--drives", "canopen", why="unknown drive family"),
    cp("busload", "--drives", "odrive", "--fd", why="FD with classic-CAN drives"),
]


def _subcommands() -> set[str]:
    return set(subcommand_parsers(cli._build_parser()))


def test_the_table_covers_every_subcommand() -> None:
    wanted = _subcommands()
    assert wanted == set(cli.SUBCOMMANDS)
    missing = sorted(wanted - {subcommand_of(c) for c in CASES})
    assert not missing, f"subcommands without an edge case: {missing}"
    print(f"\ncan-protocol edge table: {len(wanted)} commands ({', '.join(sorted(wanted))}), "
          f"{len(CASES)} cases")


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{subcommand_of(c)}: {c.why}")
def test_can_protocol_edge(case: Case, bad_files: Path) -> None:
    before = snapshot(bad_files)
    proc = run_case(case, bad_files)
    assert_clean_error(case, proc, bad_files, before)
    if case.creates:
        assert all((bad_files / name).stat().st_size > 0 for name in case.creates)
