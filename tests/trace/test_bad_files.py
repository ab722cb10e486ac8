"""Trace files that are not what they say: one TraceFileError naming the file, from the
shared check (``can_protocol.tracefile``) that the bench's readers and calibrate-radius
use; bounded memory on an over-long line; no raw bytes in any message; and the trace
commands' one-line errors (0 frames, ``--rotated`` of a missing file, output folders,
DBCs)."""

from __future__ import annotations

import gzip
import tracemalloc
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from can_protocol.tracefile import MAX_LINE_BYTES, TraceFileError, check_trace_file
from hil_bench.cli import main as cli_main
from hil_bench.trace.decode import DbcError, load_dbc
from hil_bench.trace.readers import TraceFormatError, read_trace, require_frames

DATA = Path(__file__).resolve().parents[1] / "data" / "traces"
BLF = (DATA / "python_can.blf").read_bytes()
NOISE = bytes((i * 97 + 13) % 256 for i in range(4096))
GOOD = (DATA / "candump_L.log").read_bytes()

BAD = {
    "text.blf": (b"(0.000000) vcan0 123#00\n", "not a BLF file"),
    "random.blf": (NOISE, "no LOGG signature"),
    "empty.blf": (b"", "shorter than the 72-byte header"),
    "plain.log.gz": (GOOD, "not a gzip file"),
    "cut.log.gz": (gzip.compress(GOOD)[:60], "unreadable gzip data"),
    "text.blf.gz": (gzip.compress(b"hello\n" * 20), "not a BLF file"),
}


def _write(tmp_path: Path, name: str, data: bytes) -> Path:
    path = tmp_path / name
    path.write_bytes(data)
    return path


@pytest.mark.parametrize("name", sorted(BAD))
def test_a_file_not_of_its_format_is_one_error_naming_it(tmp_path: Path, name: str) -> None:
    data, reason = BAD[name]
    path = _write(tmp_path, name, data)
    with pytest.raises(TraceFileError, match=reason) as exc:
        read_trace(path)
    assert str(path) in str(exc.value) and str(exc.value).isascii()
    assert TraceFormatError is TraceFileError


@pytest.mark.parametrize("name", sorted(BAD))
def test_calibrate_radius_gets_the_same_error(tmp_path: Path, name: str,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    from firmware_py.cli import main as firmware_main

    data, reason = BAD[name]
    path = _write(tmp_path, name, data)
    config = Path(__file__).resolve().parents[2] / "hil_bench" / "scenarios" / "radius_roll.toml"
    assert firmware_main(["calibrate-radius", "--config", str(config), "--trace", str(path),
                          "--distance", "2"]) == 2
    err = capsys.readouterr().err
    assert reason in err and str(path) in err and "Traceback" not in err


def test_a_50_mb_line_is_refused_in_bounded_memory(tmp_path: Path) -> None:
    path = tmp_path / "one_line.log"
    with path.open("wb") as f:
        f.write(GOOD)                      # 22 good lines first, then the long one
        f.write(b"(0.000000) vcan0 123#" + b"0" * (50 << 20) + b"\n")
    tracemalloc.start()
    try:
        with pytest.raises(TraceFileError, match=r"line 23 is longer than 65536 bytes"):
            read_trace(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 16 << 20, f"peak {peak / 2**20:.1f} MiB"


@pytest.mark.parametrize("suffix", [".asc", ".csv", ".log.gz"])
def test_the_line_bound_holds_for_every_text_reader(tmp_path: Path, suffix: str) -> None:
    text = b"x" * (MAX_LINE_BYTES + 1) + b"\n"
    path = _write(tmp_path, "long" + suffix, gzip.compress(text) if suffix == ".log.gz" else text)
    with pytest.raises(TraceFileError, match="line 1 is longer"):
        read_trace(path)
    ok = _write(tmp_path, "ok.log", b"x" * MAX_LINE_BYTES + b"\n")
    assert check_trace_file(ok) == ok


def test_a_binary_file_is_never_echoed_raw(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    path = _write(tmp_path, "random.log", NOISE + b"\n" + GOOD)
    trace = read_trace(path)
    assert len(trace) == 22 and trace.issues
    assert all(str(i).isascii() and str(i).isprintable() for i in trace.issues)
    assert cli_main.main(["trace", "summary", str(path)]) == 0
    captured = capsys.readouterr()
    assert captured.err.isascii() and "\x1b" not in captured.err
    binary = _write(tmp_path, "binary.log", NOISE)
    assert cli_main.main(["trace", "summary", str(binary)]) == 2
    err = capsys.readouterr().err
    assert err.isascii() and "binary data" in err and err.count("\n") == 1


def test_zero_frames_is_an_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    empty = _write(tmp_path, "empty.log", b"")
    with pytest.raises(TraceFileError, match="no CAN frames"):
        require_frames(read_trace(empty))
    for action in (["summary"], ["decode", "--out", str(tmp_path / "x.csv")]):
        assert cli_main.main(["trace", *action, str(empty)]) == 2
        assert "no CAN frames" in capsys.readouterr().err
    assert not (tmp_path / "x.csv").exists()
    assert cli_main.main(["replay", str(empty), "--to-bus", "--interface", "virtual"]) == 2
    assert "no CAN frames" in capsys.readouterr().err


def test_rotated_of_a_missing_file_is_no_such_file(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    assert cli_main.main(["trace", "summary", "--rotated", str(tmp_path / "gone.log")]) == 2
    assert "no such trace file" in capsys.readouterr().err


@pytest.mark.parametrize("action", [["decode"], ["plot", "--signals", "GyroX"]])
def test_an_output_in_a_missing_folder_is_refused_and_nothing_made(
        tmp_path: Path, action: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "nodir" / "out.png"
    with pytest.raises(SystemExit) as exit_:
        cli_main.main(["trace", action[0], str(DATA / "candump_L.log"), *action[1:],
                       "--out", str(out)])
    assert exit_.value.code == 2
    assert f"no such directory: {out.parent}" in capsys.readouterr().err
    assert not out.parent.exists()


def test_a_bad_dbc_names_the_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    garbage = _write(tmp_path, "garbage.log", NOISE)
    empty = _write(tmp_path, "empty.dbc", b'VERSION ""\n\nBU_:\n')
    for path, reason in ((tmp_path / "nonexist.dbc", "no such DBC file"),
                         (garbage, "not a readable DBC file"), (empty, "no messages")):
        with pytest.raises(DbcError, match=reason):
            load_dbc(path)
        assert cli_main.main(["trace", "summary", str(DATA / "candump_L.log"), "--dbc",
                              str(path)]) == 2
        err = capsys.readouterr().err
        assert str(path) in err and err.isascii() and err.count("\n") == 1


SUFFIXES = [".log", ".txt", ".asc", ".csv", ".blf", ".trc", ".log.gz", ".blf.gz", ".asc.gz"]


@settings(max_examples=200, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.one_of(st.binary(max_size=600),
                      st.builds(lambda a, b: a + b, st.sampled_from(
                          [b"LOGG", b"\x1f\x8b\x08\x00", b"(0.0) vcan0 123#", b"date ",
                           BLF[:144]]), st.binary(max_size=400)),
                      # a real BLF cut anywhere, or with a byte changed
                      st.integers(0, len(BLF)).map(lambda n: BLF[:n]),
                      st.tuples(st.integers(0, len(BLF) - 1), st.integers(0, 255)).map(
                          lambda t: BLF[:t[0]] + bytes([t[1]]) + BLF[t[0] + 1:])),
       suffix=st.sampled_from(SUFFIXES), compress=st.booleans())
def test_any_bytes_give_a_trace_or_a_trace_file_error(tmp_path: Path, data: bytes,
                                                      suffix: str, compress: bool) -> None:
    if compress and suffix.endswith(".gz"):
        data = gzip.compress(data)
    path = tmp_path / f"f{suffix}"
    path.write_bytes(data)
    try:
        trace = read_trace(path)
    except TraceFileError as exc:
        assert str(path) in str(exc) and str(exc).isascii()
        return
    assert all(str(i).isascii() for i in trace.issues)
