"""Atomic writes of files only their owner may read (key and freshness files)."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["write_private"]


def write_private(path: str | Path, text: str) -> None:
    """Replace ``path`` by a file holding ``text``, mode 0600, atomically.

    A temporary file in the same folder, created 0600 (never wider, whatever the umask),
    written and fsynced, renamed over ``path``, then the folder fsynced: after a crash
    the file is either the old or the new one.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    try:
        with os.fdopen(fd, "w") as out:
            out.write(text)
            out.flush()
            os.fsync(out.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    folder = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(folder)
    finally:
        os.close(folder)
