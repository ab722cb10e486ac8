"""The frames of trace files one at a time, for the MCAP exporter: what it holds does
not grow with the trace's length.

The trace commands read a whole trace into arrays (:mod:`hil_bench.trace.readers`);
the exporter needs each frame once, in file order, so it reads the files here a block
at a time instead:

* a candump log file (``.log``, ``.txt``, any other suffix, and their ``.gz``): blocks
  of :data:`BLOCK` bytes cut at a line end, each parsed with the clean-log parser of
  :mod:`hil_bench.trace.fastlog` (the recorder's own format); a block that is not clean
  is read with the line-by-line candump reader, its bad lines reported as issues. A file
  whose first block is not clean (candump's relative ``-t z``/``-t d`` stamps, the
  default ``candump`` output) is read whole with :func:`~hil_bench.trace.readers.read_trace`,
  whose stamp handling needs the whole file;
* ``.blf``, ``.trc``, ``.mf4``: python-can's readers, which are iterators; a record they
  cannot read ends the file, as it does in ``read_trace``, and is reported;
* ``.csv``, ``.asc``: read whole with ``read_trace`` (their readers report the lines
  they pass over and are kept as they are).
"""

from __future__ import annotations

import gzip
import itertools
import os
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any, BinaryIO, NamedTuple

from can_protocol.tracefile import iter_log_messages
from hil_bench.trace.candump import read_candump_text
from hil_bench.trace.fastlog import parse_clean_log
from hil_bench.trace.frames import (
    DIR_TX,
    FLAG_BRS,
    FLAG_ERROR,
    FLAG_ESI,
    FLAG_EXTENDED,
    FLAG_FD,
    FLAG_REMOTE,
    ParseIssue,
    Trace,
)
from hil_bench.trace.readers import TraceFormatError, read_trace

__all__ = ["BLOCK", "Frame", "stream_frames", "trace_frames"]

#: bytes of a candump file parsed together (about 100 000 frames of the recorder)
BLOCK = 4 << 20
_PYTHON_CAN = (".blf", ".trc", ".mf4")
_WHOLE = (".csv", ".asc")


class Frame(NamedTuple):
    """A frame read from a trace: the attributes of :class:`can.Message` that the
    conversion reads, in a tuple (made without ``can.Message``'s set-up per frame)."""

    timestamp: float
    arbitration_id: int
    is_extended_id: bool
    is_remote_frame: bool
    is_error_frame: bool
    is_fd: bool
    bitrate_switch: bool
    error_state_indicator: bool
    is_rx: bool
    dlc: int
    data: bytes
    channel: Any


def _flag_bits(f: int) -> tuple[bool, ...]:
    return (bool(f & FLAG_EXTENDED), bool(f & FLAG_REMOTE), bool(f & FLAG_ERROR),
            bool(f & FLAG_FD), bool(f & FLAG_BRS), bool(f & FLAG_ESI))


def trace_frames(trace: Trace, chunk: int = 65536) -> Iterator[Frame]:
    """Every frame of an in-memory trace, in order, made ``chunk`` frames at a time (the
    per-frame Python lists exist for one chunk only)."""
    width = trace.data.shape[1] if trace.data.ndim == 2 else 8
    bits = {f: _flag_bits(f) for f in range(64)}
    new = tuple.__new__
    for start in range(0, len(trace), chunk):
        cut = slice(start, min(start + chunk, len(trace)))
        raw = trace.data[cut].tobytes()
        names = ([trace.channels[c] for c in trace.channel[cut].tolist()] if trace.channels
                 else itertools.repeat(None))
        offsets = range(0, len(raw), width)
        for t, fid, f, d, dlc, n, ch, k in zip(
                trace.t[cut].tolist(), trace.arbitration_id[cut].tolist(),
                trace.flags[cut].tolist(), trace.direction[cut].tolist(),
                trace.dlc[cut].tolist(), trace.length[cut].tolist(), names, offsets,
                strict=False):   # offsets: one per frame; names may be endless
            b = bits[f & 63]
            yield new(Frame, (t, fid, b[0], b[1], b[2], b[3], b[4], b[5], d != DIR_TX, dlc,
                              raw[k:k + n], ch))


def stream_frames(paths: Iterable[str | os.PathLike[str]], issues: list[ParseIssue], *,
                  timestamps: str = "auto") -> Iterator[Any]:
    """The frames of ``paths`` (:class:`Frame`, or python-can's messages), file after
    file, in file order; unreadable lines are appended to ``issues`` (prefixed by the
    file's name) as they are met.

    Raises
    ------
    TraceFormatError
        A file does not exist or python-can cannot open it (when the file is reached).
    """
    for path in paths:
        p = Path(path)
        if not p.is_file():
            raise TraceFormatError(f"no such trace file: {p}")
        compressed = p.suffix.lower() == ".gz"
        suffix = (p.suffixes[-2] if compressed and len(p.suffixes) > 1 else p.suffix).lower()
        before = len(issues)
        if suffix in _PYTHON_CAN and not compressed:
            # a damaged file is the trace files' one error, as for the whole-file readers
            yield from iter_log_messages(p)
        elif suffix in _WHOLE or suffix in _PYTHON_CAN:
            trace = read_trace(p, timestamps=timestamps)
            issues.extend(trace.issues)
            yield from trace_frames(trace)
        else:
            yield from _candump(p, compressed, issues, timestamps)
        issues[before:] = [ParseIssue(x.line, x.reason, f"{p.name}: {x.text}")
                           for x in issues[before:]]


def _candump(path: Path, compressed: bool, issues: list[ParseIssue], timestamps: str
             ) -> Iterator[Frame]:
    source = str(path)
    f: BinaryIO = gzip.open(path, "rb") if compressed else path.open("rb")  # type: ignore[assignment]
    with f:
        first = True
        lines = 0
        for block in _blocks(f):
            part = parse_clean_log(block, source)
            if part is None:
                if first:               # not the recorder's format: the whole-file reader
                    f.close()
                    trace = read_trace(path, timestamps=timestamps)
                    issues.extend(trace.issues)
                    yield from trace_frames(trace)
                    return
                part = read_candump_text(block.decode("utf-8", "replace"), source=source,
                                         timestamps=timestamps)
                issues.extend(ParseIssue(x.line + lines, x.reason, x.text)
                              for x in part.issues)
            first = False
            lines += block.count(b"\n")
            yield from trace_frames(part)
        if first:                       # an empty file
            issues.extend(read_trace(path, timestamps=timestamps).issues)


def _blocks(f: BinaryIO) -> Iterator[bytes]:
    """The file in blocks of about :data:`BLOCK` bytes, each ending at a line end (the
    last one as the file ends)."""
    carry = b""
    while True:
        data = f.read(BLOCK)
        if not data:
            if carry:
                yield carry
            return
        data = carry + data
        cut = data.rfind(b"\n") + 1
        if cut == 0:
            carry = data
            continue
        carry = data[cut:]
        yield data[:cut]
