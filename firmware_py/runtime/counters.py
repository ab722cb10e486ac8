"""The operator's counter file: the E2E alive counters of the operator's command streams
between invocations of ``firmware-py command`` / ``teleop`` and the console.

The file lives in a folder only its user can enter: ``$XDG_RUNTIME_DIR/sphere-hil/``
(the per-user runtime folder of the login session), else
``$XDG_STATE_HOME/sphere-hil/`` (``~/.local/state/sphere-hil/``); never a fixed name in a
shared folder such as ``/tmp``, where anyone could plant a link to a file of the user's
to be overwritten. The folder is made with mode 0700 and, before use, checked to be a
real folder (not a link) of the user with no access for others; the file is read
without following a link (``O_NOFOLLOW``) and written as a fresh file (``O_EXCL``)
renamed over the old one. A folder that fails the check is not used: the counters
start from 0 (the controller's receiver then rejects at most one command as a counter
jump and re-synchronises), and a warning names the folder.
"""

from __future__ import annotations

import json
import logging
import os
import secrets
import stat
from pathlib import Path

__all__ = ["UnsafeStateDir", "default_state_file", "read_counters", "write_counters"]

log = logging.getLogger(__name__)

_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)


class UnsafeStateDir(OSError):
    """The counter file's folder is a link, another user's, or open to others."""


def default_state_file() -> Path:
    """The counter file in the user's private folder (module docstring)."""
    runtime = os.environ.get("XDG_RUNTIME_DIR", "")
    if runtime and Path(runtime).is_absolute():
        base = Path(runtime)
    else:
        state = os.environ.get("XDG_STATE_HOME", "")
        base = Path(state) if state and Path(state).is_absolute() \
            else Path.home() / ".local" / "state"
    return base / "sphere-hil" / "operator.json"


def private_dir(folder: Path) -> Path:
    """Make ``folder`` (mode 0700, parents as needed) or check the one there: a real
    folder owned by this user, no access for group or others; else
    :class:`UnsafeStateDir` naming it."""
    folder.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    try:
        os.mkdir(folder, 0o700)
    except FileExistsError:
        pass
    st = os.lstat(folder)
    if not stat.S_ISDIR(st.st_mode):
        raise UnsafeStateDir(f"{folder}: not a folder (a link or a file): not used for the "
                             f"operator's counters")
    if st.st_uid != os.getuid():
        raise UnsafeStateDir(f"{folder}: owned by uid {st.st_uid}, not by this user "
                             f"(uid {os.getuid()}): not used for the operator's counters")
    if st.st_mode & 0o077:
        raise UnsafeStateDir(f"{folder}: mode {stat.S_IMODE(st.st_mode):04o} lets others in "
                             f"(chmod 700 it): not used for the operator's counters")
    return folder


def _usable(state_file: Path | None) -> Path | None:
    # the default file's folder is checked (and made); a file given by the caller is
    # the caller's choice of folder
    if state_file is not None:
        return state_file
    path = default_state_file()
    try:
        private_dir(path.parent)
    except OSError as exc:
        log.warning("%s", exc)
        return None
    return path


def read_counters(state_file: Path | None = None) -> tuple[Path | None, dict]:
    """``(file, counters)``: the counter file to write back (None: none usable) and the
    counters it holds (empty when missing, unreadable, a link or not JSON)."""
    path = _usable(state_file)
    if path is None:
        return None, {}
    try:
        fd = os.open(path, os.O_RDONLY | _NOFOLLOW)
    except OSError:
        return path, {}
    try:
        with os.fdopen(fd, "rb") as fh:
            counters = json.loads(fh.read(4096))
    except (OSError, ValueError):
        return path, {}
    return path, counters if isinstance(counters, dict) else {}


def write_counters(state_file: Path | None, counters: dict) -> None:
    """Write ``counters`` to ``state_file`` (None: nothing) as a fresh file renamed over
    the old one; a failure is logged, not raised (the counters are a convenience)."""
    if state_file is None:
        return
    tmp = state_file.with_name(f".{state_file.name}.{secrets.token_hex(6)}")
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | _NOFOLLOW, 0o600)
        with os.fdopen(fd, "w") as fh:
            fh.write(json.dumps(counters))
        os.replace(tmp, state_file)     # replaces a link itself, never its target
    except OSError as exc:
        log.warning("operator counters not saved to %s: %s", state_file, exc)
        try:
            os.unlink(tmp)
        except OSError:
            pass
