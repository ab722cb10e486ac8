"""Opening a recorded trace file: every way it can be unreadable is one :class:`TraceFileError`.

python-can's readers meet a file that is not what its suffix says with whatever their
parser trips on: :class:`can.BLFReader` raises ``struct.error`` on a file shorter than
its 72-byte header and ``BLFParseError`` (an ``Exception``) on one without the ``LOGG``
signature; :mod:`gzip` raises ``BadGzipFile`` (a ``.gz`` that is not gzip),
``EOFError`` (a truncated one) or ``zlib.error`` (a corrupt one) only when it is read;
and a text reader holds a whole line in memory however long it is.  Every reader of
the project goes through :func:`check_trace_file` first, and
:func:`iter_log_messages` wraps python-can's reader, so the caller sees one error
type whose message names the file and what is wrong, in bounded memory, with no raw
bytes of the file in it (:func:`printable`).

This module imports only python-can, numpy and the standard library.
"""

from __future__ import annotations

import gzip
import os
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

import can
import numpy as np

__all__ = ["TraceFileError", "MAX_LINE_BYTES", "check_trace_file", "iter_log_messages",
           "printable", "trace_suffix"]

#: The longest line a text trace may have.  A frame's line is at most a few hundred
#: bytes (a CAN FD frame in candump's default format with ASCII art is ~300); a longer
#: one is a file of another kind, refused before any reader builds it in memory.
MAX_LINE_BYTES = 64 * 1024

_BLF_HEADER = 72            # python-can's FILE_HEADER_STRUCT.size
_GZIP_MAGIC = b"\x1f\x8b"
_CHUNK = 1 << 20
_NEWLINE = ord("\n")


class TraceFileError(ValueError):
    """A trace file cannot be read: missing, not of the format its suffix says, corrupt,
    or with an over-long line.  The message names the file and what is wrong."""


def printable(data: str | bytes, limit: int = 60) -> str:
    """``data`` as a quoted string safe on a terminal: ASCII, every other byte or
    character escaped (``\\x1b``, ``\\ufffd``), at most ``limit`` characters of it."""
    if isinstance(data, bytes):
        data = data.decode("latin-1")
    cut = len(data) > limit
    text = ascii(data[:limit])
    return text + ("..." if cut else "")


def trace_suffix(path: str | os.PathLike[str]) -> tuple[str, bool]:
    """(format suffix in lower case, gzip-compressed): ``run.blf.gz`` -> (``.blf``, True)."""
    p = Path(path)
    if p.suffix.lower() != ".gz":
        return p.suffix.lower(), False
    return (p.suffixes[-2].lower() if len(p.suffixes) > 1 else ""), True


def _read_exact(stream: BinaryIO, size: int) -> bytes:
    out = b""
    while len(out) < size:
        piece = stream.read(size - len(out))
        if not piece:
            break
        out += piece
    return out


def _check_lines(stream: BinaryIO, p: Path) -> None:
    """TraceFileError at the first line longer than :data:`MAX_LINE_BYTES`, read in
    chunks (memory: one chunk, whatever the file)."""
    line = 1
    run = 0                 # bytes of the current line in the chunks before
    while chunk := stream.read(_CHUNK):
        breaks = np.flatnonzero(np.frombuffer(chunk, dtype=np.uint8) == _NEWLINE)
        if breaks.size:
            lengths = np.concatenate(([run + breaks[0]], np.diff(breaks) - 1))
            over = np.flatnonzero(lengths > MAX_LINE_BYTES)
            if over.size:
                _too_long(p, line + int(over[0]))
            line += int(breaks.size)
            run = len(chunk) - int(breaks[-1]) - 1
        else:
            run += len(chunk)
        if run > MAX_LINE_BYTES:
            _too_long(p, line)


def _too_long(p: Path, line: int) -> None:
    raise TraceFileError(f"{p}: line {line} is longer than {MAX_LINE_BYTES} bytes: not a "
                         "text trace (candump, .asc, .csv)")


def check_trace_file(path: str | os.PathLike[str]) -> Path:
    """The path of a trace file that exists and looks like its suffix says, else
    :class:`TraceFileError` (see the module text).

    Checked: the file exists; a ``.gz`` is gzip and decompresses to its end; a
    ``.blf`` has the BLF header; a text trace has no line over :data:`MAX_LINE_BYTES`.
    An empty text file passes (it holds no frames, which the caller reports).
    """
    p = Path(path)
    if not p.exists():
        raise TraceFileError(f"no such trace file: {p}")
    if not p.is_file():
        raise TraceFileError(f"{p}: not a file")
    suffix, compressed = trace_suffix(p)
    try:
        with p.open("rb") as raw:
            stream: BinaryIO = raw
            if compressed:
                magic = raw.read(2)
                if magic != _GZIP_MAGIC:
                    raise TraceFileError(f"{p}: not a gzip file (a .gz trace is gzip-compressed;"
                                         f" this one starts with {printable(magic)})")
                raw.seek(0)
                stream = gzip.GzipFile(fileobj=raw, mode="rb")  # type: ignore[assignment]
            if suffix == ".blf":
                head = _read_exact(stream, _BLF_HEADER)
                if len(head) < _BLF_HEADER or head[:4] != b"LOGG":
                    what = (f"{len(head)} bytes, shorter than the {_BLF_HEADER}-byte header"
                            if len(head) < _BLF_HEADER else
                            f"no LOGG signature; it starts with {printable(head[:8])}")
                    raise TraceFileError(f"{p}: not a BLF file ({what})")
            elif suffix != ".mf4":
                _check_lines(stream, p)
    except (OSError, EOFError, zlib.error) as exc:
        raise TraceFileError(f"{p}: unreadable{' gzip data' if compressed else ''}: "
                             f"{type(exc).__name__}: {exc}") from None
    return p


def iter_log_messages(path: str | os.PathLike[str]) -> Iterator[can.Message]:
    """The frames of ``path`` through python-can's :class:`can.LogReader`, after
    :func:`check_trace_file`; any failure of the reader is a :class:`TraceFileError`
    naming the file and how many frames came before it."""
    p = check_trace_file(path)
    count = 0
    try:
        reader = can.LogReader(str(p))
    except Exception as exc:  # python-can's readers raise their parser's errors as they are
        raise TraceFileError(f"{p}: not readable as a trace: {type(exc).__name__}: "
                             f"{printable(str(exc), 120)}") from None
    try:
        iterator = iter(reader)
        while True:
            try:
                msg = next(iterator)
            except StopIteration:
                return
            except Exception as exc:  # as above: struct.error, BLFParseError, zlib.error...
                raise TraceFileError(f"{p}: unreadable after frame {count}: "
                                     f"{type(exc).__name__}: {printable(str(exc), 120)}"
                                     ) from None
            count += 1
            yield msg
    finally:
        reader.stop()
