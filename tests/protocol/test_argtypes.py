"""The argparse type functions of the command lines (``can_protocol.argtypes``), and
``can-protocol busload`` refusing what they refuse."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from can_protocol.argtypes import input_file, number, output_dir, output_file
from can_protocol.cli import main


def test_number_bounds_and_non_finite_values() -> None:
    rate = number(minimum=0, exclusive_minimum=True)
    assert rate("500") == 500.0 and rate("1e-3") == 1e-3
    for bad in ("0", "-5", "nan", "inf", "-inf", "x", ""):
        with pytest.raises(argparse.ArgumentTypeError, match="must be a number > 0|not a number"):
            rate(bad)
    bitrate = number(minimum=10_000, maximum=1_000_000, integer=True)
    assert bitrate("500000") == 500_000
    with pytest.raises(argparse.ArgumentTypeError, match="integer from 10000 to 1000000"):
        bitrate("0")
    with pytest.raises(argparse.ArgumentTypeError, match="not an integer"):
        bitrate("1.5")
    assert number(minimum=0, allow_inf=True)("inf") == float("inf")


def test_output_file_needs_an_existing_folder(tmp_path: Path) -> None:
    assert output_file(str(tmp_path / "x.csv")) == tmp_path / "x.csv"
    with pytest.raises(argparse.ArgumentTypeError, match="no such directory"):
        output_file(str(tmp_path / "nodir" / "x.csv"))
    (tmp_path / "afile").write_text("")
    with pytest.raises(argparse.ArgumentTypeError, match="not a directory"):
        output_file(str(tmp_path / "afile" / "x.csv"))
    with pytest.raises(argparse.ArgumentTypeError, match="is a directory"):
        output_file(str(tmp_path))
    assert not (tmp_path / "nodir").exists()


def test_output_dir_may_be_new_but_not_through_a_file(tmp_path: Path) -> None:
    assert output_dir(str(tmp_path / "a" / "b")) == tmp_path / "a" / "b"
    (tmp_path / "afile").write_text("")
    for bad in ("afile", "afile/sub"):
        with pytest.raises(argparse.ArgumentTypeError, match="not a folder"):
            output_dir(str(tmp_path / bad))
    assert not (tmp_path / "a").exists()
    with pytest.raises(argparse.ArgumentTypeError, match="no such file"):
        input_file(str(tmp_path / "nope.csv"))


@pytest.mark.parametrize("args, option", [
    (["--rate", "0"], "--rate"), (["--rate", "-5"], "--rate"), (["--rate", "nan"], "--rate"),
    (["--rate", "inf"], "--rate"), (["--bitrate", "0"], "--bitrate"),
    (["--fd", "--data-bitrate", "1"], "--data-bitrate"),
    (["--fd", "--data-bitrate", "500000"], "--data-bitrate"),
    (["--drives", "odrive", "--heartbeat-hz", "-1"], "--heartbeat-hz"),
])
def test_busload_refuses_out_of_range_numbers(args: list[str], option: str,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    try:
        status = main(["busload", *args])
    except SystemExit as exc:
        status = exc.code
    assert status == 2
    err = capsys.readouterr().err
    assert f"argument {option}:" in err and "Traceback" not in err
