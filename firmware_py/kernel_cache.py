"""Where the compiled numba kernels live: one cache directory per version of the kernels.

numba's on-disk cache (``cache=True``) is keyed on the source file of the cached function
only, so a kernel whose *callee* in another file changed would silently load the old
machine code. Here the cache directory itself is keyed on a hash of every project source
file that defines numba kernels (``firmware_py`` and ``hil_bench``) and of the project
modules those import, transitively (the globals a kernel reads are frozen into its
machine code), the numba / llvmlite / numpy
and Python versions and the target CPU (``NUMBA_CPU_NAME`` or the host's, plus
``NUMBA_CPU_FEATURES``): a change anywhere in a kernel module lands in a fresh directory,
so a stale entry cannot be loaded.

The base directory, first that is set:

1. ``--cache-dir`` of the command line (:func:`configure` with ``base``);
2. ``$FIRMWARE_PY_CACHE_DIR``;
3. ``$NUMBA_CACHE_DIR`` (taken as the base, the key is appended; a directory that is
   already a key, as exported by :func:`configure`, stands for its parent);
4. ``$XDG_CACHE_HOME/sphere-hil/numba``, else ``~/.cache/sphere-hil/numba``.

numba reads ``NUMBA_CACHE_DIR`` when it is imported (``numba.core.config``) and picks a
function's cache directory when the function is decorated, so :func:`configure` must run
before the first kernel module is imported: ``firmware_py/__init__.py`` calls
:func:`configure_default` (the bench's kernel modules import ``firmware_py`` first too),
and the command line calls :func:`configure` again before it imports the runtime.

Standard library only (plus ``llvmlite`` for the host CPU name); numba is not imported.
"""

from __future__ import annotations

import hashlib
import os
import re
import sys
import tempfile
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

__all__ = ["CacheError", "CacheInfo", "KERNEL_ROOTS", "cache_key", "configure",
           "configure_default", "current", "kernel_sources", "resolve_base"]

_PACKAGE = Path(__file__).resolve().parent
#: Packages whose numba kernels share the cache (the controller's and the bench's).
KERNEL_ROOTS: tuple[Path, ...] = (_PACKAGE, _PACKAGE.parent / "hil_bench")
_ENV_BASE = "FIRMWARE_PY_CACHE_DIR"
_ENV_NUMBA = "NUMBA_CACHE_DIR"
_KEY_NAME = re.compile(r"^[0-9a-f]{16}$")


class CacheError(OSError):
    """The kernel cache directory cannot be created or written."""


@dataclass(frozen=True)
class CacheInfo:
    """The configured cache: ``base`` (as set), ``path`` (``base/<key>``, what numba uses),
    ``key``, ``source`` (which setting chose the base), ``sources`` (files hashed) and
    ``error`` (why no cache is used, or None)."""

    base: Path
    path: Path
    key: str
    source: str
    sources: int
    error: str | None = None


_current: CacheInfo | None = None


_KERNEL = re.compile(
    rb"^\s*@(?:numba\.)?(?:njit|jit|vectorize|guvectorize|cfunc|overload\w*)\b", re.M)


def _imports(text: str, packages: str) -> list[str]:
    """Project modules named in ``text``'s imports (``from a.b import c`` names ``a.b``
    and ``a.b.c``, one of which is a module)."""
    found: list[str] = []
    pattern = (rf"^\s*from\s+((?:{packages})(?:\.\w+)*)\s+import\s+\(?([\w\s,]+)"
               rf"|^\s*import\s+((?:{packages})(?:\.\w+)*)")
    for frm, names, plain in re.findall(pattern, text, re.M):
        found.append(frm or plain)
        if frm:
            found.extend(f"{frm}.{n}" for n in re.findall(r"\w+", names))
    return found


def kernel_sources(roots: tuple[Path, ...] = KERNEL_ROOTS) -> list[Path]:
    """The ``.py`` files under ``roots`` that define numba kernels, and every project
    module they import, transitively (a kernel freezes the module globals it reads, such
    as index constants, at compile time). Sorted."""
    roots = tuple(r for r in roots if r.is_dir())
    packages = "|".join(re.escape(r.name) for r in roots)
    by_module: dict[str, Path] = {}
    for root in roots:
        for path in root.rglob("*.py"):
            if "__pycache__" in path.parts:
                continue
            parts = path.relative_to(root.parent).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            by_module[".".join(parts)] = path
    todo = [p for p in by_module.values() if _KERNEL.search(p.read_bytes())]
    seen = set(todo)
    while todo:
        for name in _imports(todo.pop().read_text(), packages):
            path = by_module.get(name)
            if path is not None and path not in seen:
                seen.add(path)
                todo.append(path)
    return sorted(seen)


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "absent"


def _cpu_name() -> str:
    name = os.environ.get("NUMBA_CPU_NAME", "")
    if name and name != "host":
        return name
    try:
        import llvmlite.binding as llvm

        return llvm.get_host_cpu_name()
    except (ImportError, OSError):  # no llvmlite: numba cannot run either
        return "unknown"


def cache_key(roots: tuple[Path, ...] = KERNEL_ROOTS) -> tuple[str, int]:
    """``(key, number of files hashed)``: a SHA-256 prefix of the kernel sources under
    ``roots`` (relative path and content), the toolchain versions and the target CPU."""
    h = hashlib.sha256()
    files = kernel_sources(roots)
    for path in files:
        rel = next((path.relative_to(r.parent) for r in roots if path.is_relative_to(r)), path)
        h.update(str(rel).encode() + b"\0" + path.read_bytes() + b"\0")
    tools = (f"py{sys.version_info[0]}.{sys.version_info[1]}", _version("numba"),
             _version("llvmlite"), _version("numpy"), _cpu_name(),
             os.environ.get("NUMBA_CPU_FEATURES", ""))
    h.update("|".join(tools).encode())
    return h.hexdigest()[:16], len(files)


def resolve_base(base: str | os.PathLike[str] | None = None) -> tuple[Path, str]:
    """The base directory and the setting it came from (see the module docstring)."""
    if base is not None:
        return Path(base), "--cache-dir"
    if os.environ.get(_ENV_BASE):
        return Path(os.environ[_ENV_BASE]), _ENV_BASE
    if os.environ.get(_ENV_NUMBA):
        numba_dir = Path(os.environ[_ENV_NUMBA])
        if _KEY_NAME.match(numba_dir.name):   # exported by configure(): its parent is the base
            ours = _current is not None and numba_dir == _current.path
            return numba_dir.parent, _current.source if ours else _ENV_NUMBA
        return numba_dir, _ENV_NUMBA
    xdg = os.environ.get("XDG_CACHE_HOME")
    root = Path(xdg) if xdg else Path.home() / ".cache"
    return root / "sphere-hil" / "numba", "default"


def _ensure_writable(path: Path) -> None:
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".probe-"):
            pass
    except OSError as exc:
        raise CacheError(f"kernel cache directory {path} is not writable: "
                         f"{exc.strerror or exc}") from exc


def configure(base: str | os.PathLike[str] | None = None,
              roots: tuple[Path, ...] = KERNEL_ROOTS, *, strict: bool = True) -> CacheInfo:
    """Point numba's cache at ``<base>/<key>`` (created, checked writable).

    Sets ``NUMBA_CACHE_DIR`` (a child process inheriting it recognises the key as the
    last component and derives the same directory; a harness that sets its own
    ``NUMBA_CACHE_DIR`` for a child overrides it) and reloads numba's configuration when
    numba is already imported. Kernels decorated before this call keep their old
    directory.
    strict : raise :class:`CacheError` when the directory is not writable; otherwise
    leave numba's own choice and record the reason in ``CacheInfo.error``.
    """
    global _current
    base_path, source = resolve_base(base)
    key, n = cache_key(roots)
    path = base_path / key
    try:
        _ensure_writable(path)
    except CacheError as exc:
        if strict:
            raise
        _current = CacheInfo(base_path, path, key, source, n, error=str(exc))
        return _current
    os.environ[_ENV_NUMBA] = str(path)
    numba_config = sys.modules.get("numba.core.config")
    if numba_config is not None:
        numba_config.reload_config()
    _current = CacheInfo(base_path, path, key, source, n)
    return _current


def configure_default() -> CacheInfo:
    """:func:`configure` from the environment, never raising (import time)."""
    return configure(None, strict=False)


def current() -> CacheInfo | None:
    """The last configuration (None before any)."""
    return _current
