"""Key files of the authenticated bus: AES-128 keys with key ids, never shown.

A key file is JSON, readable by its owner only (mode 0600)::

    {"format": "sphere-secoc-keys/1", "current": 1, "keys": {"1": "<32 hex digits>"}}

It may hold a second key (rotation, docs/protocol.md "Keys"): receivers accept frames under any
key of the file whose id a sender's freshness sync names; senders use ``current``.
:class:`SecretKey` keeps the bytes out of ``repr``, ``str``, pickling and every error
message, so a key cannot reach a log, a trace, a report or an exception text by accident.
"""

from __future__ import annotations

import json
import os
import secrets
import stat
from pathlib import Path
from typing import NamedTuple

from can_protocol.secoc.private_file import write_private

__all__ = [
    "FORMAT",
    "KEY_ID_MAX",
    "KeyFileError",
    "KeyRing",
    "SecretKey",
    "add_next_key",
    "generate_key_file",
    "load_key_file",
    "promote_next_key",
    "retire_old_keys",
]

FORMAT = "sphere-secoc-keys/1"
KEY_ID_MAX = 15  # the 4-bit KeyId of the freshness sync
KEY_BYTES = 16


class KeyFileError(ValueError):
    """A key file that cannot be used; the message names the file, never a key."""


class SecretKey:
    """One AES-128 key and its id; ``repr`` and ``str`` show the id only."""

    __slots__ = ("_material", "key_id")

    def __init__(self, key_id: int, material: bytes) -> None:
        if not 0 <= key_id <= KEY_ID_MAX:
            raise ValueError(f"key id must be in 0..{KEY_ID_MAX}, got {key_id!r}")
        if not isinstance(material, bytes | bytearray) or len(material) != KEY_BYTES:
            raise ValueError(f"an AES-128 key is {KEY_BYTES} bytes")
        self.key_id = key_id
        self._material = bytes(material)

    def material(self) -> bytes:
        """The key bytes, for the MAC engine only."""
        return self._material

    def __repr__(self) -> str:
        return f"SecretKey(id={self.key_id})"

    __str__ = __repr__

    def __reduce__(self):
        raise TypeError("a SecretKey is not pickled (its bytes stay in its key file)")


class KeyRing(NamedTuple):
    """The keys of one file: ``current`` signs, every key in ``keys`` verifies."""

    current: SecretKey
    keys: dict[int, SecretKey]
    path: str

    def get(self, key_id: int) -> SecretKey | None:
        """The key with id ``key_id``, or None when the file does not hold it."""
        return self.keys.get(key_id)


def _write_private(path: Path, data: dict) -> None:
    write_private(path, json.dumps(data, indent=1, sort_keys=True) + "\n")


def generate_key_file(path: str | Path, key_id: int = 1) -> KeyRing:
    """Write a new key file at ``path`` with one random key (id ``key_id``), mode 0600.

    Refuses (:class:`KeyFileError`) to overwrite an existing file: a key in use is
    replaced by rotation (:func:`add_next_key`), not by accident.
    """
    path = Path(path)
    if path.exists() or path.is_symlink():
        raise KeyFileError(f"{path}: exists; not overwriting a key file")
    if not path.parent.is_dir():
        raise KeyFileError(f"{path}: folder {path.parent} does not exist")
    key = SecretKey(key_id, secrets.token_bytes(KEY_BYTES))
    _write_private(path, {"format": FORMAT, "current": key_id,
                          "keys": {str(key_id): key.material().hex()}})
    return KeyRing(key, {key_id: key}, str(path))


def add_next_key(path: str | Path) -> KeyRing:
    """Add a new random key (the next id, mod 16) to the key file, keeping ``current``.

    Installed on every node, the next key is accepted everywhere before any sender
    switches to it (docs/protocol.md, "Keys").
    """
    ring = load_key_file(path)
    new_id = (ring.current.key_id + len(ring.keys)) % (KEY_ID_MAX + 1)
    if new_id in ring.keys:
        raise KeyFileError(f"{path}: no free key id for a next key")
    keys = dict(ring.keys)
    keys[new_id] = SecretKey(new_id, secrets.token_bytes(KEY_BYTES))
    return _rewrite(path, ring.current.key_id, keys)


def _rewrite(path: str | Path, current: int, keys: dict[int, SecretKey]) -> KeyRing:
    _write_private(Path(path), {"format": FORMAT, "current": current,
                                "keys": {str(i): k.material().hex() for i, k in keys.items()}})
    return KeyRing(keys[current], keys, str(path))


def promote_next_key(path: str | Path) -> KeyRing:
    """Make the newest key of the file the current one; the others stay accepted."""
    ring = load_key_file(path)
    if len(ring.keys) < 2:
        raise KeyFileError(f"{path}: holds one key; add a next key first")
    newest = max(ring.keys, key=lambda i: (i - ring.current.key_id) % (KEY_ID_MAX + 1))
    return _rewrite(path, newest, dict(ring.keys))


def retire_old_keys(path: str | Path) -> KeyRing:
    """Drop every key of the file but the current one (the end of a rotation)."""
    ring = load_key_file(path)
    return _rewrite(path, ring.current.key_id, {ring.current.key_id: ring.current})


def load_key_file(path: str | Path) -> KeyRing:
    """Read a key file; :class:`KeyFileError` naming the file when it is missing, not a
    regular file, unreadable, readable or writable by group or others, or malformed."""
    path = Path(path)
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise KeyFileError(f"{path}: key file missing (make one with "
                           "'firmware-py keys generate --out FILE')") from None
    except OSError as exc:
        raise KeyFileError(f"{path}: key file cannot be read ({exc.strerror})") from None
    if not stat.S_ISREG(info.st_mode):
        raise KeyFileError(f"{path}: not a regular file")
    if info.st_mode & 0o077:
        raise KeyFileError(f"{path}: key file is accessible by group or others (mode "
                           f"{stat.S_IMODE(info.st_mode):04o}); chmod 600 it")
    try:
        text = path.read_text()
    except OSError as exc:
        raise KeyFileError(f"{path}: key file cannot be read ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise KeyFileError(f"{path}: not a key file (not text)") from None
    return _parse(text, str(path))


def _parse(text: str, name: str) -> KeyRing:
    try:
        data = json.loads(text)
    except ValueError:
        raise KeyFileError(f"{name}: not a key file (not JSON)") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise KeyFileError(f"{name}: not a key file (format is not {FORMAT})")
    raw = data.get("keys")
    if not isinstance(raw, dict) or not raw:
        raise KeyFileError(f"{name}: no keys")
    keys: dict[int, SecretKey] = {}
    for ident, hexkey in raw.items():
        try:
            key_id = int(ident)
            material = bytes.fromhex(hexkey) if isinstance(hexkey, str) else b""
            keys[key_id] = SecretKey(key_id, material)
        except ValueError:
            raise KeyFileError(f"{name}: key {ident!r} is not a key id 0..{KEY_ID_MAX} "
                               f"with {KEY_BYTES * 2} hex digits") from None
    current = data.get("current")
    if not isinstance(current, int) or current not in keys:
        raise KeyFileError(f"{name}: 'current' names no key of the file")
    return KeyRing(keys[current], keys, name)
