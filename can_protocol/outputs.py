"""The rule for the output files of the project's tools: the folder must exist.

A tool writes an output file (a recording, a DBC, a CSV, a plot) only into a folder
that is already there: a mistyped folder is a one-line error ``no such directory: ...``
and nothing is created, not a tree of new folders in a place nobody meant. Folders a
command owns as a whole (the report folder of ``hil-bench demo --out DIR``) are not
output files and are not under this rule.

Standard library only, so that any command line can check its arguments before it
imports anything heavy.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

__all__ = ["OutputPathError", "check_output_file", "output_file_argument"]


class OutputPathError(ValueError):
    """An output file cannot be written where it was asked to be (no such folder, or
    the path is a folder)."""


def check_output_file(path: str | os.PathLike[str]) -> Path:
    """``path`` as a :class:`~pathlib.Path` if its parent folder exists and ``path`` is
    not itself a folder; else :class:`OutputPathError` naming the folder. Nothing is
    created."""
    target = Path(path)
    parent = target.parent
    if not parent.is_dir():
        what = "not a directory" if parent.exists() else "no such directory"
        raise OutputPathError(f"{what}: {parent} (for the output file {target})")
    if target.is_dir():
        raise OutputPathError(f"is a directory, not a file: {target}")
    return target


def output_file_argument(text: str) -> str:
    """argparse ``type=`` of an output file argument (:func:`check_output_file`)."""
    try:
        check_output_file(text)
    except OutputPathError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text
