"""``hil-bench``: one console script, one module per subcommand (cantools style).

Each module in :data:`SUBCOMMANDS` lives in ``hil_bench/cli/`` and defines
``add_subparser(subparsers)``, which registers its parser and sets ``func`` to a
small ``_do_x(args) -> int`` that only calls library code.  A subcommand whose
optional dependency is missing is reported when it is called; the others still work.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from collections.abc import Sequence

__all__ = ["main", "SUBCOMMANDS"]

SUBCOMMANDS: tuple[str, ...] = (
    "reproduce",
    "vm",
    "trace",
    "replay",
    "emulate",
    "demo",
    "study",
    "arm64",
    "campaign",
)


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hil-bench",
        description="Plant emulator, scenarios, reproduction and trace tools for the sphere robot.",
    )
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    subparsers.required = True
    for name in SUBCOMMANDS:
        try:
            module = importlib.import_module(f"hil_bench.cli.{name}")
        except ImportError as exc:
            broken = subparsers.add_parser(name, help=f"(unavailable: {exc})")
            broken.set_defaults(func=lambda _args, exc=exc, name=name: _unavailable(name, exc))
            continue
        module.add_subparser(subparsers)
    return parser


def _unavailable(name: str, exc: ImportError) -> int:
    print(f"hil-bench {name}: unavailable: {exc}", file=sys.stderr)
    return 2


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``hil-bench``; returns the process exit status."""
    from can_protocol.shell import remember_interrupts

    args = _build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.WARNING - 10 * min(args.verbose, 2),
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    restore = remember_interrupts()   # a Ctrl-C a finaliser swallows still stops the run
    try:
        return int(args.func(args) or 0)
    finally:
        restore()


if __name__ == "__main__":
    sys.exit(main())
