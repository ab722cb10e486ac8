"""Every ``hil-bench`` command against bad arguments and bad files: one clear line, exit 2.

Each row runs the real console script in a fresh folder holding the bad files of
:func:`~tests.edges.harness_bench.bad_files`; nothing may be created or changed there.
Every case fails at validation (no VM boots, no run starts).  A subcommand the parser
has and the table does not fails :func:`test_every_subcommand_has_cases`.
"""

from __future__ import annotations

import argparse
import os
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import pytest

from hil_bench.cli.main import _build_parser
from tests.edges.harness_bench import (
    DATA,
    SCENARIOS,
    Case,
    assert_clean_error,
    bad_files,
    run_case,
    snapshot,
)

HB = "hil-bench"
GOOD = str(DATA / "candump_L.log")
DEMO = str(SCENARIOS / "hil_demo.toml")


def _trace_file_cases(action: str, extra: list[str]) -> list[Case]:
    files = {
        "missing.log": "no such file", "empty.log": "empty: no frames",
        "empty.blf": "empty .blf", "random.blf": "random bytes as .blf",
        "text.blf": "text as .blf", "truncated.blf": "a BLF cut after 200 bytes",
        "random.log": "random bytes as candump", "notgzip.log.gz": ".gz that is not gzip",
        "truncated.log.gz": "gzip cut short", "longline.log": "a 70 kB line",
    }
    return [Case([HB, "trace", action, name, *extra], why) for name, why in files.items()]


CASES: list[Case] = [
    # trace summary / decode / plot / export
    *_trace_file_cases("summary", []),
    *_trace_file_cases("export", ["--mcap", "x.mcap"]),
    Case([HB, "trace", "export", GOOD, "--mcap", "nodir/x.mcap"], "output folder missing"),
    Case([HB, "trace", "export", GOOD, "--mcap", "x.mcap", "--config", "missing.toml"],
         "missing scenario: no MCAP made"),
    Case([HB, "trace", "export", GOOD, "--mcap", "x.mcap", "--dbc", "garbage.dbc"],
         "export takes no --dbc"),
    Case([HB, "trace", "summary", "--rotated", "missing.log"], "--rotated of a missing file"),
    Case([HB, "trace", "summary", GOOD, "--dbc", "missing.dbc"], "missing DBC"),
    Case([HB, "trace", "summary", GOOD, "--dbc", "garbage.dbc"], "random bytes as DBC"),
    Case([HB, "trace", "summary", GOOD, "--dbc", "random.log"], "a .log as DBC"),
    Case([HB, "trace", "decode", "random.blf", "--out", "x.csv"], "bad trace: no CSV made"),
    Case([HB, "trace", "decode", "empty.log", "--out", "x.csv"], "no frames: no CSV made"),
    Case([HB, "trace", "decode", GOOD, "--out", "nodir/x.csv"], "output folder missing"),
    Case([HB, "trace", "decode", GOOD, "--out", "afile/x.csv"], "output folder is a file"),
    Case([HB, "trace", "decode", GOOD, "--out", "."], "output is a folder"),
    Case([HB, "trace", "decode", GOOD, "--out", "x.csv", "--dbc", "/nonexist.dbc"],
         "missing DBC: no CSV made"),
    Case([HB, "trace", "plot", GOOD, "--signals", "GyroX", "--out", "nodir/p.png"],
         "output folder missing"),
    Case([HB, "trace", "plot", GOOD, "--signals", "NoSuchSignal", "--out", "p.png"],
         "unknown signal: no image made"),
    Case([HB, "trace", "plot", "text.blf", "--signals", "GyroX", "--out", "p.png"],
         "bad trace: no image made"),
    # replay
    Case([HB, "replay", "missing.log", "--config", DEMO], "no such trace"),
    Case([HB, "replay", "empty.log", "--config", DEMO], "empty trace: no verdict"),
    Case([HB, "replay", "random.blf", "--config", DEMO], "random bytes as .blf"),
    Case([HB, "replay", "notgzip.log.gz", "--to-bus"], ".gz that is not gzip"),
    Case([HB, "replay", GOOD], "neither --config nor --to-bus"),
    Case([HB, "replay", GOOD, "--config", "missing.toml"], "missing scenario"),
    Case([HB, "replay", GOOD, "--to-bus", "--dbc", "garbage.dbc"], "random bytes as DBC"),
    *[Case([HB, "replay", GOOD, "--to-bus", "--speed", v], f"--speed {v}")
      for v in ("0", "-1", "nan", "inf")],
    Case([HB, "replay", GOOD, "--to-bus", "--loop", "-1"], "negative --loop"),
    Case([HB, "replay", GOOD, "--to-bus", "--gap-ms", "nan"], "NaN --gap-ms"),
    Case([HB, "replay", GOOD, "--to-bus", "--interface", "socketcan", "--channel", "can9"],
         "no such CAN device (or no CAN in the kernel)"),
    Case([HB, "replay", GOOD, "--to-bus", "--interface", "carrier-pigeon"], "bad interface"),
    # demo
    *[Case([HB, "demo", "--duration", v, "--out", "d"], f"--duration {v}")
      for v in ("nan", "-1", "0")],
    Case([HB, "demo", "--seed", "x", "--out", "d"], "--seed not an integer"),
    Case([HB, "demo", "--config", "missing.toml", "--out", "d"], "missing scenario"),
    Case([HB, "demo", "--operator", "missing.csv", "--out", "d"], "missing operator script"),
    Case([HB, "demo", "--dump-config", "nodir/x.toml"], "output folder missing"),
    Case([HB, "demo", "--out", "afile/x"], "report folder through a file"),
    # emulate
    Case([HB, "emulate"], "--config is required"),
    Case([HB, "emulate", "--config", "missing.toml"], "missing scenario"),
    Case([HB, "emulate", "--config", DEMO, "--duration", "nan"], "NaN --duration"),
    Case([HB, "emulate", "--config", DEMO, "--timeout", "0"], "zero --timeout"),
    Case([HB, "emulate", "--config", DEMO, "--startup-timeout", "-1"], "negative timeout"),
    Case([HB, "emulate", "--config", DEMO, "--record", "nodir/x.log"],
         "recording folder missing"),
    Case([HB, "emulate", "--config", DEMO, "--record-max-bytes", "10M"],
         "--record-max-bytes without --record"),
    Case([HB, "emulate", "--config", DEMO, "--record", "x.log", "--record-max-bytes", "-5"],
         "negative size"),
    Case([HB, "emulate", "--config", DEMO, "--fault", "bogus"], "unknown fault kind"),
    Case([HB, "emulate", "--config", DEMO, "--interface", "socketcan", "--channel", "can9"],
         "no such CAN device (or no CAN in the kernel)"),
    # reproduce, study, campaign
    Case([HB, "reproduce"], "--out is required"),
    Case([HB, "reproduce", "--out", "afile/x", "--quick"], "report folder through a file"),
    Case([HB, "reproduce", "--out", "r", "--only", "nosuch"], "unknown scenario key"),
    Case([HB, "study", "ball-paper"], "--out is required"),
    Case([HB, "study", "ball-paper", "--out", "afile/x", "--quick"],
         "report folder through a file"),
    Case([HB, "study", "no-such-study"], "unknown study"),
    Case([HB, "campaign", "--spec", "missing.toml", "--out", "c"], "missing spec"),
    Case([HB, "campaign", "--spec", "quick", "--out", "c", "--workers", "-1"],
         "negative --workers"),
    Case([HB, "campaign", "--spec", "quick", "--out", "c", "--limit", "0"], "zero --limit"),
    Case([HB, "campaign", "--spec", "quick", "--out", "c", "--rerun", "-1"], "negative index"),
    Case([HB, "campaign", "--spec", "quick", "--out", "afile/x"], "folder through a file"),
    # vm, arm64 (nothing boots: every case fails before)
    Case([HB, "vm", "check", "--bogus"], "unknown option"),
    Case([HB, "vm", "run"], "no command to run"),
    Case([HB, "vm", "run", "--timeout", "0", "--", "true"], "zero --timeout"),
    Case([HB, "vm", "run", "--backend", "bogus", "--", "true"], "unknown backend"),
    Case([HB, "vm", "run", "--out", "afile/x", "--", "true"], "run folder through a file"),
    Case([HB, "arm64", "check", "--bogus"], "unknown option"),
    Case([HB, "arm64", "replay", "--trace", "missing.log", "--config", DEMO],
         "missing trace"),
    Case([HB, "arm64", "replay", "--trace", GOOD], "--trace without --config"),
    Case([HB, "arm64", "replay", "--out", "afile/x"], "folder through a file"),
    Case([HB, "arm64", "run", "--out", "o", "--"], "no command to run"),
    Case([HB, "nosuch"], "unknown command"),
]


def _leaves(parser: argparse.ArgumentParser, prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    """Every command path of ``parser`` that takes no further subcommand."""
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        return [prefix]
    out = []
    for name, child in subs[0].choices.items():
        out.extend(_leaves(child, (*prefix, name)))
    return out


def test_every_subcommand_has_cases() -> None:
    leaves = _leaves(_build_parser())
    covered = {tuple(c.cmd[1:1 + len(leaf)]) for leaf in leaves for c in CASES}
    missing = [" ".join(leaf) for leaf in leaves if leaf not in covered]
    assert not missing, f"hil-bench commands without edge cases: {missing}"
    assert len(leaves) >= 14


@pytest.fixture(scope="module")
def ran(tmp_path_factory: pytest.TempPathFactory) -> list[tuple[Any, Path, dict]]:
    """Every case run once, a few at a time (each a subprocess in its own folder)."""
    prepared = []
    for i, _ in enumerate(CASES):
        folder = tmp_path_factory.mktemp(f"edge{i}")
        bad_files(folder)
        prepared.append((folder, snapshot(folder)))
    with ThreadPoolExecutor(max_workers=max(2, os.cpu_count() or 2)) as pool:
        procs = list(pool.map(lambda job: run_case(job[0], job[1][0]),
                              zip(CASES, prepared, strict=True)))
    return [(proc, folder, before) for proc, (folder, before) in
            zip(procs, prepared, strict=True)]


@pytest.mark.slow
@pytest.mark.parametrize("index", range(len(CASES)),
                         ids=[" ".join(c.cmd[1:])[:80] for c in CASES])
def test_bad_input_is_one_clear_line(index: int, ran: list[tuple[Any, Path, dict]]) -> None:
    proc, folder, before = ran[index]
    assert_clean_error(CASES[index], proc, folder, before)
