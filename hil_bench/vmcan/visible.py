"""Host directories the guest must still see although its own tmpfs mounts cover them.

The guest chroots into the host's root, shared read-only over 9p, but mounts fresh tmpfs
file systems on ``/tmp`` and ``/run`` (:data:`HIDDEN_ROOTS`, see
:func:`hil_bench.vmcan.initramfs.init_script`). Whatever the command needs from the host
under those must be bound back at its own path: the checkout, the working directory and
the interpreter the caller runs with -- its executable, its prefixes (a virtual
environment and the base installation it points to) and every entry of ``sys.path``
(site-packages, an editable install's source tree, a ``.pth`` file's directories).

Pure functions on paths; :func:`interpreter_paths` reads ``sys`` of this process.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterable, Sequence
from pathlib import PurePosixPath

__all__ = ["HIDDEN_ROOTS", "interpreter_paths", "hidden_root", "paths_to_keep"]

#: host directories the guest replaces by its own (empty) tmpfs
HIDDEN_ROOTS = ("/tmp", "/run")


def interpreter_paths() -> list[str]:
    """Every directory this interpreter reads from: the executable's directory (as
    called and resolved), ``sys.prefix``, ``sys.exec_prefix``, ``sys.base_prefix``,
    ``sys.base_exec_prefix`` and the entries of ``sys.path`` (the directory of an entry
    that is a file, such as a zip archive). Entries that are not paths are left out."""
    exe = sys.executable
    out = [os.path.dirname(exe), os.path.dirname(os.path.realpath(exe)),
           sys.prefix, sys.exec_prefix, sys.base_prefix, sys.base_exec_prefix]
    for entry in sys.path:
        if not entry or not os.path.isabs(entry):
            continue  # '' (the working directory, kept by the caller) or a path hook name
        out.append(entry if os.path.isdir(entry) else os.path.dirname(entry))
    return out


def hidden_root(path: str, hidden: Sequence[str] = HIDDEN_ROOTS) -> str | None:
    """The root of ``hidden`` that ``path`` (absolute) lies strictly under, else None."""
    p = PurePosixPath(path)
    for root in hidden:
        if p != PurePosixPath(root) and p.is_relative_to(root):
            return root
    return None


def paths_to_keep(paths: Iterable[str], hidden: Sequence[str] = HIDDEN_ROOTS) -> list[str]:
    """The existing directories among ``paths`` and their resolved forms (symlinks
    followed) that a hidden root covers, normalised, without duplicates and without
    any that lies inside another kept one (its bind mount already shows it)."""
    found: set[str] = set()
    for raw in paths:
        if not raw or not os.path.isabs(raw):
            continue
        for p in (os.path.normpath(raw), os.path.realpath(raw)):
            if hidden_root(p, hidden) is not None and os.path.isdir(p):
                found.add(p)
    ordered = sorted(found, key=lambda p: (len(PurePosixPath(p).parts), p))
    kept: list[str] = []
    for p in ordered:
        if not any(PurePosixPath(p).is_relative_to(k) for k in kept):
            kept.append(p)
    return kept
