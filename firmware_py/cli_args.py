"""argparse ``type=`` checks of ``firmware-py``'s numbers: a value that makes no sense
(``nan``, ``inf``, a negative or zero time) is refused when the command line is read,
with the option's name, before anything is imported or opened.

Standard library only.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

__all__ = ["finite", "positive", "non_negative", "positive_int"]


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def _checked(test: Callable[[float], bool], what: str) -> Callable[[str], float]:
    def convert(text: str) -> float:
        value = _number(text)
        if not test(value):
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
        return value
    convert.__name__ = f"number {what}"
    return convert


#: a finite number
finite: Callable[[str], float] = _checked(lambda v: True, "finite")
#: a finite number > 0 (durations, timeouts, speeds, distances)
positive: Callable[[str], float] = _checked(lambda v: v > 0.0, "a finite number > 0")
#: a finite number >= 0
non_negative: Callable[[str], float] = _checked(lambda v: v >= 0.0, "a finite number >= 0")


def positive_int(text: str) -> int:
    """An integer >= 1 (step counts)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}")
    return value


def add_auth_arguments(parser: argparse.ArgumentParser) -> None:
    """``--key FILE`` and ``--freshness DIR`` of an operator tool on an authenticated bus."""
    parser.add_argument("--key", metavar="FILE", default=None,
                        help="the bus's key file (firmware-py keys generate): every command "
                             "carries its MAC, as an authenticated controller requires; the "
                             "E-stop needs none")
    parser.add_argument("--freshness", metavar="DIR", default=None,
                        help="with --key: this tool's freshness folder (default "
                             "FILE.operator, made on first use)")


def operator_auth(args: argparse.Namespace):
    """The operator tool's secure node from ``--key``/``--freshness`` (None without
    ``--key``); raises KeyFileError / FreshnessStateError naming the file."""
    if args.key is None:
        return None
    from firmware_py.runtime.operator import operator_node

    return operator_node(args.key, args.freshness)
