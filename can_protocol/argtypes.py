"""argparse ``type=`` functions of the project's command lines: checked before any work.

A value argparse refuses is one line, ``PROG: error: argument --rate: ...``, exit 2,
before the command imports anything heavy or touches a file.  Each message says the
allowed range.

* :func:`number` builds a float (or int) type with bounds; NaN and infinities are refused
  unless asked for.
* :func:`output_file`: a file the command writes; its folder must exist (a mistyped
  folder is not created behind the user's back) and the path must not be a folder.
* :func:`output_dir`: a folder the command owns (a report folder); it is created with
  its parents if missing, but nothing on the way may be a file.
* :func:`input_file`: a file the command reads; it must exist.

This module imports only the standard library.
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Callable
from pathlib import Path

__all__ = ["number", "output_file", "output_dir", "input_file", "check_output_file",
           "OutputPathError"]


class OutputPathError(ValueError):
    """An output file that cannot be written where it was asked for."""


def number(*, minimum: float | None = None, maximum: float | None = None,
           exclusive_minimum: bool = False, integer: bool = False,
           allow_inf: bool = False) -> Callable[[str], float]:
    """An argparse type: a finite number (int if ``integer``) within the bounds.

    ``exclusive_minimum`` makes the lower bound strict (``> 0`` for a rate).
    """
    kind = "an integer" if integer else "a number"
    if minimum is not None and maximum is not None and not exclusive_minimum:
        allowed = f"{kind} from {_fmt(minimum)} to {_fmt(maximum)}"
    else:
        low = "" if minimum is None else f"{'>' if exclusive_minimum else '>='} {_fmt(minimum)}"
        high = "" if maximum is None else f"<= {_fmt(maximum)}"
        allowed = " ".join([kind, " and ".join(x for x in (low, high) if x)]).strip()

    def parse(text: str) -> float:
        try:
            value: float = int(text) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {kind}") from None
        if math.isnan(value) or (math.isinf(value) and not allow_inf):
            raise argparse.ArgumentTypeError(f"{text!r}: must be {allowed} (finite)")
        if minimum is not None and (value < minimum or (exclusive_minimum and value == minimum)):
            raise argparse.ArgumentTypeError(f"{text!r}: must be {allowed}")
        if maximum is not None and value > maximum:
            raise argparse.ArgumentTypeError(f"{text!r}: must be {allowed}")
        return value

    parse.__name__ = "integer" if integer else "number"  # argparse's "invalid <name> value"
    return parse


def _fmt(value: float) -> str:
    return str(int(value)) if float(value).is_integer() and abs(value) < 1e16 else f"{value:g}"


def check_output_file(path: str | os.PathLike[str]) -> Path:
    """``path`` as a :class:`Path` if a file can be created there: its folder exists and
    is a folder, and ``path`` is not itself a folder; else :class:`OutputPathError`."""
    p = Path(path)
    parent = p.parent
    if not parent.exists():
        raise OutputPathError(f"no such directory: {parent} (for {p}); create it first")
    if not parent.is_dir():
        raise OutputPathError(f"not a directory: {parent} (for {p})")
    if p.is_dir():
        raise OutputPathError(f"{p} is a directory, not a file")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputPathError(f"cannot write in {parent} (for {p}): permission denied")
    return p


def output_file(text: str) -> Path:
    """An argparse type: :func:`check_output_file`."""
    try:
        return check_output_file(text)
    except OutputPathError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def output_dir(text: str) -> Path:
    """An argparse type: a folder that is or can be created (no file on its way)."""
    p = Path(text)
    probe = p
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        what = "is a file" if probe == p else f"{probe} is a file"
        raise argparse.ArgumentTypeError(f"{p}: not a folder ({what})")
    return p


def input_file(text: str) -> Path:
    """An argparse type: a file that exists."""
    p = Path(text)
    if not p.exists():
        raise argparse.ArgumentTypeError(f"no such file: {p}")
    if not p.is_file():
        raise argparse.ArgumentTypeError(f"{p} is not a file")
    return p
