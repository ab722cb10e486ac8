"""The table-driven edge test of the console commands: a command line, why it is wrong,
the exit status it must end with and the files it may create.

:func:`make_bad_files` puts the usual wrong inputs in a test's folder (missing, empty,
random bytes, truncated, wrong format, a file where a folder belongs, NaN / inf /
negative values in an otherwise good scenario); a case names them by their file names,
relative to the folder, which is the command's working directory. :func:`run_case` runs
the command in a subprocess (no terminal, stdin empty) and :func:`assert_clean_error`
checks what a user must get: the exit status, one error line naming what was wrong
(a token of the command line: the bad path, option or key), no traceback, and no file
created or changed outside ``case.creates``.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import random
import subprocess
import sys
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from hil_bench.scenario import scenario_path

__all__ = ["Case", "run_case", "assert_clean_error", "make_bad_files", "snapshot", "TRIED",
           "subcommand_of", "subcommand_parsers", "GOOD_VALUES"]

ROOT = Path(__file__).resolve().parents[2]

#: console script -> module run with ``python -m`` (the working tree's code)
PROGRAMS = {"firmware-py": "firmware_py.cli", "can-protocol": "can_protocol.cli",
            "hil-bench": "hil_bench.cli.main"}

#: arguments that are right in every case (the bad thing is elsewhere on the line)
GOOD_VALUES = frozenset({"ok.toml", "ok.log", "virtual", "edge", "--no-verify"})

#: cases run in this session, per program (printed at the end by tests/edges/conftest.py)
TRIED: Counter[str] = Counter()

TIMEOUT_S = 90.0


@dataclass(frozen=True)
class Case:
    """One command line (``cmd[0]`` a console script), why it is wrong, the exit status
    it must give and the files (relative to the working folder) it may create."""

    cmd: list[str]
    why: str
    exit: int = 2
    creates: tuple[str, ...] = ()


def subcommand_of(case: Case) -> str:
    """The subcommand of a case (``command`` cases: ``command <what>``)."""
    words = [w for w in case.cmd[1:] if not w.startswith("-")]
    if not words:
        return ""
    if case.cmd[0] == "firmware-py" and words[0] == "command" and len(words) > 1:
        return f"command {words[1]}"
    return words[0]


def subcommand_parsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    """A command line's subcommands and their parsers (what its edge table must cover)."""
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def make_bad_files(folder: Path) -> Path:
    """The wrong inputs of the table in ``folder`` (and a good scenario, ``ok.toml``)."""
    demo = scenario_path("hil_demo").read_text()
    rng = random.Random(23)
    noise = bytes(rng.randrange(256) for _ in range(4096))
    files: dict[str, bytes | str] = {
        "ok.toml": demo,
        "ok.log": "(1.000000) vcan0 042#0102 R\n",
        "empty.toml": "", "empty.log": "", "empty.csv": "",
        "random.toml": noise, "random.log": noise, "random.csv": noise, "random.bin": noise,
        "truncated.toml": demo[: demo.index("[law.gains]") + 8],
        "wrong.toml": "(1.000000) vcan0 042#0102 R\n(1.002000) vcan0 043#0304 R\n",
        "wrong.log": demo,
        "nan.toml": demo.replace("kp = 1.0", "kp = nan", 1),
        "inf.toml": demo.replace("torque_limit_nm = 2.5", "torque_limit_nm = inf", 1),
        "negative.toml": demo.replace("rate_hz = 500.0", "rate_hz = -5.0", 1),
        "torque.toml": demo.replace("torque_limit_nm = 2.5", "torque_limit_nm = 1e9", 1),
        "binref.toml": demo.replace('kind = "rolling"',
                                    'kind = "path_file"\nfile = "random.csv"', 1),
        "odrive.toml": demo + '\n[drives]\nkind = "odrive"\n',
        "notadir": "a file where a folder is expected\n",
    }
    for name, content in files.items():
        path = folder / name
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content)
    assert "kp = nan" in files["nan.toml"] and "= 1e9" in files["torque.toml"]
    return folder


def snapshot(folder: Path) -> dict[str, str]:
    """Every file and folder under ``folder``: relative path -> digest of its content
    (folders: ``"dir"``)."""
    out: dict[str, str] = {}
    for path in sorted(folder.rglob("*")):
        rel = str(path.relative_to(folder))
        if path.is_symlink() or not path.is_dir():
            data = path.read_bytes() if path.is_file() else os.readlink(path).encode()
            out[rel] = hashlib.sha256(data).hexdigest()
        else:
            out[rel] = "dir"
    return out


def run_case(case: Case, tmp_path: Path) -> subprocess.CompletedProcess:
    """Run ``case.cmd`` as a subprocess in ``tmp_path`` without a terminal; the user's
    runtime folder (the operator's counters) is a private folder beside ``tmp_path``."""
    program, *args = case.cmd
    runtime = tmp_path.with_name(tmp_path.name + ".run")
    runtime.mkdir(mode=0o700, exist_ok=True)
    env = dict(os.environ, PYTHONPATH=str(ROOT), XDG_RUNTIME_DIR=str(runtime),
               COLUMNS="100")
    TRIED[program] += 1
    return subprocess.run([sys.executable, "-m", PROGRAMS[program], *args], cwd=tmp_path,
                          env=env, stdin=subprocess.DEVNULL, capture_output=True, text=True,
                          timeout=TIMEOUT_S)


def _names(case: Case) -> list[str]:
    """What an error line may name: the tokens of the command line that are not a good
    value (or the option in front of one), keys of ``KEY=VALUE`` and file names."""
    out: list[str] = []
    args = case.cmd[1:]
    for i, tok in enumerate(args):
        if tok in GOOD_VALUES or (i + 1 < len(args) and args[i + 1] in GOOD_VALUES
                                  and tok.startswith("-")):
            continue
        if tok == subcommand_of(case).split()[-1]:
            continue
        out.append(tok)
        if "=" in tok:
            out.append(tok.split("=", 1)[0])
        if "/" in tok:
            out.append(Path(tok).name)
            out.append(str(Path(tok).parent))
    return [n for n in out if n]


def assert_clean_error(case: Case, proc: subprocess.CompletedProcess, tmp_path: Path,
                       before_files: dict[str, str]) -> None:
    """What every bad input must give (module docstring); the message says which."""
    what = f"{' '.join(case.cmd)}  ({case.why})"
    both = proc.stdout + proc.stderr
    assert "Traceback" not in both, f"{what}: traceback\n{proc.stderr}"
    assert proc.returncode == case.exit, (
        f"{what}: exit {proc.returncode}, expected {case.exit}\n{proc.stderr}")
    if case.exit != 0:
        errors = [ln for ln in proc.stderr.splitlines() if "error" in ln.lower()]
        assert len(errors) == 1, f"{what}: expected one error line, got\n{proc.stderr}"
        line = errors[0]
        if "the following arguments are required: --" in line:
            pass                            # argparse names the option that is missing
        elif names := _names(case):
            assert any(n in line for n in names), (
                f"{what}: the error names none of {names}: {line}")
        else:                               # nothing on the line is wrong: the command is
            assert subcommand_of(case).split()[-1] in line, f"{what}: {line}"
    after = snapshot(tmp_path)
    changed = sorted(k for k in set(after) | set(before_files)
                     if after.get(k) != before_files.get(k) and k not in case.creates)
    assert not changed, f"{what}: created or changed {changed}"
