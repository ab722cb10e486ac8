"""Table-driven edge cases of the console commands: run one, check it failed cleanly.

A :class:`Case` is a command line, why it must fail, the exit status it must end with and
the files it may create.  :func:`run_case` runs it as a user would (a subprocess in
``tmp_path``, no terminal on stdin, a time limit); :func:`assert_clean_error` checks
that it said so in one line naming the bad path, option or value, without a traceback,
and left every file in ``tmp_path`` as it was (except ``creates``).
:func:`bad_files` writes the usual bad inputs into ``tmp_path``.
"""

from __future__ import annotations

import gzip
import os
import random
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

__all__ = ["Case", "run_case", "assert_clean_error", "snapshot", "bad_files", "TRIED",
           "ROOT", "DATA"]

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "tests" / "data" / "traces"
SCENARIOS = ROOT / "hil_bench" / "scenarios"
TIMEOUT_S = 180.0

#: The console scripts and the module whose ``main`` they run.
_SCRIPTS = {"hil-bench": "hil_bench.cli.main", "firmware-py": "firmware_py.cli",
            "can-protocol": "can_protocol.cli"}

#: Every case :func:`run_case` ran in this session (the run prints the count).
TRIED: list[Case] = []


@dataclass(frozen=True)
class Case:
    """One bad command line: ``cmd`` (console script first) must exit ``exit`` with one
    clear line, for the reason ``why``, creating nothing but ``creates`` (paths
    relative to the case's folder)."""

    cmd: list[str]
    why: str
    exit: int = 2
    creates: tuple[str, ...] = ()


def _argv(cmd: list[str]) -> list[str]:
    script = shutil.which(cmd[0])
    if script is not None:
        return [script, *cmd[1:]]
    module = _SCRIPTS[cmd[0]]  # not installed: the same entry point through the interpreter
    return [sys.executable, "-c", f"import sys; from {module} import main; "
            f"sys.argv[0] = {cmd[0]!r}; sys.exit(main(sys.argv[1:]))", *cmd[1:]]


def run_case(case: Case, tmp_path: Path) -> subprocess.CompletedProcess:
    """Run ``case.cmd`` in ``tmp_path`` with this checkout's code, stdin closed."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    env.setdefault("MPLBACKEND", "Agg")
    TRIED.append(case)
    return subprocess.run(_argv(case.cmd), cwd=tmp_path, stdin=subprocess.DEVNULL,
                          capture_output=True, text=True, timeout=TIMEOUT_S, env=env)


def snapshot(root: Path) -> dict[str, tuple[int, int, bytes]]:
    """Every file and folder under ``root``: (size, mtime_ns, head) by relative path."""
    out: dict[str, tuple[int, int, bytes]] = {}
    for path in root.rglob("*"):
        st = path.lstat()
        head = b"<dir>" if path.is_dir() else path.read_bytes()[:4096]
        out[str(path.relative_to(root))] = (st.st_size, st.st_mtime_ns, head)
    return out


def _is_usage(line: str) -> bool:
    return line.startswith("usage:") or line.startswith(" ")


def _needles(cmd: list[str]) -> list[str]:
    """What an error may name: options, values and files of the command line (not the
    console script and its subcommand words)."""
    words = 1
    while words < len(cmd) and not cmd[words].startswith("-") and "." not in cmd[words] \
            and "/" not in cmd[words]:
        words += 1
    out = []
    for token in cmd[words:]:
        if token == "--":
            continue
        out.append(token.split("=", 1)[0] if token.startswith("--") else token)
    return out or cmd[1:]


def assert_clean_error(case: Case, proc: subprocess.CompletedProcess, tmp_path: Path,
                       before_files: dict[str, tuple[int, int, bytes]]) -> None:
    """The exit status is ``case.exit``; stderr holds one line (besides argparse's usage)
    and it names something of the command line; no traceback; no file in ``tmp_path``
    created or changed outside ``case.creates``."""
    shown = f"{case.cmd} ({case.why})\nstdout: {proc.stdout[-2000:]}\nstderr: {proc.stderr[-2000:]}"
    assert proc.returncode == case.exit, f"exit {proc.returncode}, want {case.exit}: {shown}"
    for stream in (proc.stdout, proc.stderr):
        assert "Traceback" not in stream, shown
    lines = [x for x in proc.stderr.splitlines() if x.strip() and not _is_usage(x)]
    assert len(lines) == 1, f"want one error line, got {len(lines)}: {shown}"
    line = lines[0]
    assert line.isascii() and line.isprintable(), f"raw bytes on the terminal: {shown}"
    # an option that is missing altogether is named in ``why``
    needles = _needles(case.cmd) + [w.strip(",.;:()") for w in case.why.split()
                                    if w.startswith("--")]
    assert any(n in line for n in needles), f"the error names none of {needles}: {shown}"
    after = snapshot(tmp_path)
    allowed = set(case.creates)

    def owned(name: str) -> bool:
        return any(name == a or name.startswith(a.rstrip("/") + "/") for a in allowed)

    created = sorted(k for k in after.keys() - before_files.keys() if not owned(k))
    changed = sorted(k for k in after.keys() & before_files.keys()
                     if after[k] != before_files[k] and not owned(k))
    removed = sorted(before_files.keys() - after.keys())
    assert not created and not changed and not removed, (
        f"files touched: created {created}, changed {changed}, removed {removed}: {shown}")


def bad_files(tmp_path: Path) -> dict[str, Path]:
    """Bad inputs in ``tmp_path``, by name (the file names are the keys; ``missing``
    names a file that is not there)."""
    rng = random.Random(23)
    noise = bytes(rng.randrange(256) for _ in range(4096))
    good = (DATA / "candump_L.log").read_bytes()
    files = {
        "empty.log": b"",
        "empty.blf": b"",
        "random.blf": noise,
        "random.log": noise,
        "text.blf": b"(0.000000) vcan0 123#00\n",
        "notgzip.log.gz": good,
        "truncated.log.gz": gzip.compress(good)[:60],
        "truncated.blf": (DATA / "python_can.blf").read_bytes()[:200],
        "longline.log": b"(0.000000) vcan0 123#" + b"0" * (70 * 1024) + b"\n",
        "garbage.dbc": noise,
        "afile": b"a file, not a folder\n",
        "good.log": good,
    }
    out = {}
    for name, data in files.items():
        path = tmp_path / name
        path.write_bytes(data)
        out[name] = path
    out["missing"] = tmp_path / "missing.log"
    return out
