"""Every ``firmware-py`` subcommand against bad arguments and bad files (tests.edges.harness):
one error line naming what was wrong, exit 2, no traceback, nothing created.

Bus commands use ``--interface virtual`` (no CAN needed) or a SocketCAN channel that
does not exist (the error names it and says what to do). Most cases fail when the
command line is read, before the controller is imported; those that load a scenario
take a few seconds each.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from firmware_py import cli
from tests.edges.harness import (
    Case,
    assert_clean_error,
    run_case,
    snapshot,
    subcommand_of,
    subcommand_parsers,
)

V = ["--interface", "virtual", "--channel", "edge"]
NO_CAN = ["--interface", "socketcan", "--channel", "nocan7"]


def fw(*args: str, why: str, exit: int = 2, creates: tuple[str, ...] = ()) -> Case:
    return Case(["firmware-py", *args], why, exit, creates)


CASES: list[Case] = [
    # run: the scenario file
    fw("run", "--config", "missing.toml", *V, why="missing config"),
    fw("run", "--config", "empty.toml", *V, why="empty config"),
    fw("run", "--config", "random.toml", *V, why="random bytes as config"),
    fw("run", "--config", "truncated.toml", *V, why="truncated config"),
    fw("run", "--config", "wrong.toml", *V, why="a trace given as config"),
    fw("run", "--config", "notadir", *V, why="plain text as config"),
    fw("run", "--config", ".", *V, why="a folder as config"),
    fw("run", "--config", "nan.toml", *V, why="kp = nan in the file"),
    fw("run", "--config", "inf.toml", *V, why="torque_limit_nm = inf in the file"),
    fw("run", "--config", "negative.toml", *V, why="rate_hz = -5 in the file"),
    fw("run", "--config", "torque.toml", *V, why="torque limit beyond the DBC's range"),
    fw("run", "--config", "binref.toml", *V, why="binary reference.file"),
    fw("run", "--config", "odrive.toml", *V, why="ODrive drives without joints"),
    # run: numbers and output paths
    fw("run", "--config", "ok.toml", *V, "--duration", "nan", why="duration nan"),
    fw("run", "--config", "ok.toml", *V, "--duration", "inf", why="duration inf"),
    fw("run", "--config", "ok.toml", *V, "--duration", "-1", why="negative duration"),
    fw("run", "--config", "ok.toml", *V, "--duration", "0", why="zero duration"),
    fw("run", "--config", "ok.toml", *V, "--duration", "soon", why="duration not a number"),
    fw("run", "--config", "ok.toml", *V, "--max-steps", "0", why="zero steps"),
    fw("run", "--config", "ok.toml", *V, "--idle-timeout", "nan", why="idle timeout nan"),
    fw("run", "--config", "ok.toml", *V, "--startup-timeout", "-1",
       why="negative start-up timeout"),
    fw("run", "--config", "ok.toml", *V, "--record", "nodir/x.log",
       why="record into a missing folder"),
    fw("run", "--config", "ok.toml", *V, "--record", "notadir/x.log",
       why="record under a file"),
    fw("run", "--config", "ok.toml", *V, "--record", "x.mp3", why="unknown trace suffix"),
    fw("run", "--config", "ok.toml", *V, "--record", "x.log", "--record-max-bytes", "0",
       why="zero rotation size"),
    fw("run", "--config", "ok.toml", *V, "--record-max-bytes", "10M",
       why="rotation without a recording"),
    fw("run", "--config", "ok.toml", "--interface", "can", why="unknown interface"),
    fw("run", "--config", "ok.toml", *NO_CAN, "--duration", "1", why="no such CAN channel"),
    fw("run", *V, why="no --config"),
    # command: every kind
    fw("command", "arm", *NO_CAN, why="arm on a missing CAN channel"),
    fw("command", "disarm", *NO_CAN, why="disarm on a missing CAN channel"),
    fw("command", "clear", *NO_CAN, why="clear on a missing CAN channel"),
    fw("command", "release", *NO_CAN, why="release on a missing CAN channel"),
    fw("command", "estop", "--interface", "serial", why="unknown interface"),
    fw("command", "launch", *V, why="unknown command"),
    fw("command", "drive", "--vx", "nan", *V, why="vx nan"),
    fw("command", "drive", "--vy", "inf", *V, why="vy inf"),
    fw("command", "drive", "--for", "-1", *V, why="negative drive time"),
    fw("command", "drive", "--for", "nan", *V, why="drive time nan"),
    fw("command", "drive", "--to", "1", "nan", *V, why="target y nan"),
    fw("command", "drive", "--to", "100", "0", *V, why="target beyond the frame's range"),
    fw("command", "drive", "--to", "1", "1", "--speed", "2", *V, why="cruise speed > 0.75"),
    fw("command", "drive", "--to", "1", "1", "--speed", "-1", *V, why="negative speed"),
    # bridge (the live Foxglove server): its arguments are refused before it binds
    fw("bridge", *V, "--foxglove", "nowhere", "--nice", "0", why="--foxglove not HOST:PORT"),
    fw("bridge", *V, "--foxglove", "127.0.0.1:99999", "--nice", "0", why="port out of range"),
    fw("bridge", *V, "--nice", "20", why="niceness out of range"),
    fw("bridge", *V, "--config", "missing.toml", "--nice", "0", why="missing config"),
    fw("bridge", *V, "--config", "random.toml", "--nice", "0", why="random bytes as config"),
    # monitor
    fw("monitor", "--trace", "missing.log", "--nice", "0", why="missing trace"),
    fw("monitor", "--trace", "ok.log", "--refresh", "0", "--nice", "0", why="zero refresh"),
    fw("monitor", "--trace", "ok.log", "--refresh", "nan", "--nice", "0", why="refresh nan"),
    fw("monitor", "--trace", "ok.log", "--speed", "-1", "--nice", "0", why="negative speed"),
    fw("monitor", "--trace", "ok.log", "--nice", "20", why="niceness out of range"),
    fw("monitor", "--config", "random.toml", "--trace", "ok.log", "--nice", "0",
       why="random bytes as config"),
    fw("monitor", "--config", "missing.toml", *V, "--nice", "0", why="missing config"),
    fw("monitor", *V, why="no terminal"),
    fw("monitor", "--trace", "ok.log", why="no terminal for a trace"),
    # teleop
    fw("teleop", *V, why="no terminal"),
    fw("teleop", "--step", "0", *V, why="zero step"),
    fw("teleop", "--max-speed", "nan", *V, why="speed limit nan"),
    # calibrate-radius
    fw("calibrate-radius", "--config", "ok.toml", "--trace", "missing.log", "--distance",
       "1", why="missing trace"),
    fw("calibrate-radius", "--config", "missing.toml", "--trace", "ok.log", "--distance",
       "1", why="missing config"),
    fw("calibrate-radius", "--config", "random.toml", "--trace", "ok.log", "--distance",
       "1", why="random bytes as config"),
    fw("calibrate-radius", "--config", "ok.toml", "--trace", "ok.log", "--distance", "0",
       why="zero distance"),
    fw("calibrate-radius", "--config", "ok.toml", "--trace", "ok.log", "--distance", "nan",
       why="distance nan"),
    fw("calibrate-radius", "--config", "ok.toml", "--trace", "ok.log", "--distance", "1",
       "--distance-std", "-0.1", why="negative standard deviation"),
    fw("calibrate-radius", "--config", "ok.toml", "--trace", "ok.log", "--distance", "1",
       "--end", "inf", why="end inf"),
    fw("calibrate-radius", "--config", "ok.toml", "--distance", "1", why="no --trace"),
    # precompile
    fw("precompile", "--config", "missing.toml", "--no-verify", why="missing config"),
    fw("precompile", "--config", "random.toml", "--no-verify", why="random bytes as config"),
    fw("precompile", "--cache-dir", "notadir/cache", "--no-verify",
       why="cache folder under a file"),
    # keys
    fw("keys", "generate", "--out", "nodir/bus.key", why="key file into a missing folder"),
    fw("keys", "generate", "--out", "notadir/bus.key", why="key file under a file"),
    fw("keys", "generate", "--out", "empty.toml", why="key file over an existing file"),
    fw("keys", "generate", "--out", "bus.key", "--key-id", "16", why="key id beyond 15"),
    fw("keys", "generate", "--out", "bus.key", "--key-id", "one", why="key id not a number"),
    fw("keys", "generate", why="no --out"),
    fw("keys", "next", "--file", "missing.key", why="missing key file"),
    fw("keys", "next", "--file", "random.toml", why="a key file readable by others"),
    fw("keys", "promote", "--file", ".", why="a folder as key file"),
    fw("keys", "retire", "--file", "notadir/bus.key", why="key file under a file"),
    fw("keys", why="no action"),
]


def _subcommands() -> set[str]:
    """Every subcommand of the parser, ``command``'s kinds each on their own."""
    parsers = subcommand_parsers(cli._build_parser())
    names = set(parsers)
    command = parsers["command"]
    what = next(a for a in command._actions if a.dest == "what")
    names.discard("command")
    return names | {f"command {w}" for w in what.choices}


def test_the_table_covers_every_subcommand() -> None:
    wanted = _subcommands()
    covered = {subcommand_of(c) for c in CASES}
    missing = sorted(wanted - covered)
    assert not missing, f"subcommands without an edge case: {missing}"
    print(f"\nfirmware-py edge table: {len(wanted)} commands "
          f"({', '.join(sorted(wanted))}), {len(CASES)} cases")


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{subcommand_of(c)}: {c.why}")
def test_firmware_py_edge(case: Case, bad_files: Path) -> None:
    before = snapshot(bad_files)
    proc = run_case(case, bad_files)
    assert_clean_error(case, proc, bad_files, before)
