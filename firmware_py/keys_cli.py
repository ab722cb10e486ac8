"""``firmware-py keys``: make and rotate the bus's key file (can_protocol.secoc.keys).

    firmware-py keys generate --out FILE [--key-id N]
    firmware-py keys next --file FILE       (add the next key: accepted, not used yet)
    firmware-py keys promote --file FILE    (sign with the newest key, accept the others)
    firmware-py keys retire --file FILE     (keep only the current key)

The file is written with mode 0600; no command prints a key. docs/protocol.md ("Keys")
gives the rotation procedure.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

__all__ = ["add_keys_parser"]


def _key_id(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if not 0 <= value <= 15:
        raise argparse.ArgumentTypeError(f"must be a key id 0..15, got {text!r}")
    return value


def add_keys_parser(sub: Any) -> None:
    """Register the ``keys`` subcommand on an argparse subparsers object."""
    keys = sub.add_parser("keys", help="make or rotate the key file of the authenticated bus")
    actions = keys.add_subparsers(dest="keys_action", metavar="ACTION")
    actions.required = True
    gen = actions.add_parser("generate", help="write a new key file (mode 0600)")
    gen.add_argument("--out", required=True, metavar="FILE", help="the key file to create")
    gen.add_argument("--key-id", type=_key_id, default=1, metavar="N",
                     help="id of the key, 0..15 (default 1)")
    for name, text in (("next", "add the next key (accepted everywhere, not used yet)"),
                       ("promote", "make the newest key the current one"),
                       ("retire", "drop every key but the current one")):
        action = actions.add_parser(name, help=text)
        action.add_argument("--file", required=True, metavar="FILE", help="the key file")
    keys.set_defaults(func=_do_keys)


def _do_keys(args: argparse.Namespace) -> int:
    from can_protocol.secoc import keys

    action = args.keys_action
    try:
        if action == "generate":
            ring = keys.generate_key_file(args.out, args.key_id)
        else:
            change = {"next": keys.add_next_key, "promote": keys.promote_next_key,
                      "retire": keys.retire_old_keys}[action]
            ring = change(args.file)
    except keys.KeyFileError as exc:
        print(f"firmware-py keys {action}: error: {exc}", file=sys.stderr)
        return 2
    print(f"firmware-py: key file {ring.path}: keys {sorted(ring.keys)}, current "
          f"{ring.current.key_id} (mode 0600)", file=sys.stderr)
    return 0
