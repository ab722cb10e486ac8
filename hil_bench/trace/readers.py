"""Open any trace file the bench meets: candump, python-can formats, our recordings.

========================  =================================================
suffix                    reader
========================  =================================================
``.log`` ``.txt`` other   :func:`hil_bench.trace.fastlog.parse_clean_log` for a
                          clean log file, else
                          :func:`hil_bench.trace.candump.read_candump_text`
                          (candump ``-l``/``-L``, default format, python-can
                          ``.log``, this project's recorder)
``.csv``                  python-can :class:`can.CSVWriter` layout, read here
                          line by line so a bad line is reported, not fatal
``.asc``                  :func:`hil_bench.trace.asc.read_asc_lines`: python-can's
                          :class:`can.ASCReader`, fed line by line so that the
                          lines it passes over are reported, not lost quietly
``.blf`` ``.trc``         python-can's readers (:class:`can.LogReader`)
``.mf4``
``<any>.gz``              the same, gzip-compressed
========================  =================================================

Every reader returns a :class:`~hil_bench.trace.frames.Trace`; lines that could
not be read are in ``trace.issues`` with their line numbers.  A file that cannot be
read at all (missing, not of its suffix's format, a line over
:data:`can_protocol.tracefile.MAX_LINE_BYTES`) is refused by
:func:`can_protocol.tracefile.check_trace_file` before any reader runs, as one
:class:`TraceFormatError` naming the file; :func:`require_frames` refuses a trace that
holds no frame, for the tools that have nothing to do with one.
"""

from __future__ import annotations

import base64
import binascii
import gzip
import io
import os
import re
from collections.abc import Iterable
from pathlib import Path

from can_protocol.tracefile import (
    TraceFileError,
    check_trace_file,
    iter_log_messages,
    printable,
    trace_suffix,
)
from hil_bench.trace.asc import read_asc_lines
from hil_bench.trace.candump import read_candump_text
from hil_bench.trace.fastlog import parse_clean_log
from hil_bench.trace.frames import (
    DIR_UNKNOWN,
    FLAG_ERROR,
    FLAG_EXTENDED,
    FLAG_REMOTE,
    FrameColumns,
    ParseIssue,
    Trace,
)

__all__ = ["read_trace", "read_traces", "rotated_parts", "require_frames", "TraceFormatError"]

_PYTHON_CAN_SUFFIXES = (".blf", ".trc", ".mf4")


#: The file cannot be read as a trace at all: the shared reader's error, under the name
#: the bench's callers catch it by.
TraceFormatError = TraceFileError


def _open_text(path: Path, compressed: bool) -> io.TextIOBase:
    if compressed:
        return gzip.open(path, "rt", encoding="utf-8", errors="replace")  # type: ignore[return-value]
    return path.open("r", encoding="utf-8", errors="replace", newline="")


def _read_csv(lines: Iterable[str], source: str) -> Trace:
    columns = FrameColumns()
    issues: list[ParseIssue] = []
    for number, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line or (number == 1 and line.startswith("timestamp")):
            continue
        parts = line.split(",")
        if len(parts) != 7:
            issues.append(ParseIssue(number, "truncated" if len(parts) < 7 else "fields",
                                     line[:120]))
            continue
        ts, arb, ext, remote, error, dlc, data = parts
        try:
            payload = base64.b64decode(data, validate=True)
            flags = ((FLAG_EXTENDED if ext == "1" else 0) | (FLAG_REMOTE if remote == "1" else 0)
                     | (FLAG_ERROR if error == "1" else 0))
            length = int(dlc)
            if length > 8 or len(payload) > 8:
                raise ValueError("dlc")
            columns.append(float(ts), int(arb, 16), flags, DIR_UNKNOWN, length, payload, "")
        except (ValueError, binascii.Error) as exc:
            issues.append(ParseIssue(number, "dlc" if str(exc) == "dlc" else "bad_value",
                                     line[:120]))
    return columns.freeze(source=source, fmt="csv", issues=issues)


def _read_python_can(path: Path, source: str) -> Trace:
    columns = FrameColumns()
    issues: list[ParseIssue] = []
    try:
        for msg in iter_log_messages(path):
            columns.append_message(msg)
    except TraceFileError as exc:
        if not columns.t:
            raise
        # python-can's readers stop at the first bad record: the frames before it stay
        issues.append(ParseIssue(0, f"unreadable_after_frame_{len(columns.t)}",
                                 str(exc).removeprefix(f"{path}: ")[:120]))
    fmt = path.suffixes[-2 if path.suffix.lower() == ".gz" else -1].lstrip(".").lower()
    return columns.freeze(source=source, fmt=fmt, issues=issues)


def read_trace(path: str | os.PathLike[str], *, timestamps: str = "auto") -> Trace:
    """Read one trace file; the format follows the suffix (see the module table).

    Parameters
    ----------
    path : str or path-like
    timestamps : ``"auto"``, ``"zero"`` or ``"delta"``
        For candump's relative stamps (``-t z`` / ``-t d``), see
        :func:`~hil_bench.trace.candump.read_candump_lines`.

    Raises
    ------
    TraceFormatError
        The file does not exist, is not of its suffix's format, has an over-long line,
        or python-can cannot open it (the message names the file).
    """
    p = check_trace_file(path)
    suffix, compressed = trace_suffix(p)
    source = str(p)
    if suffix in _PYTHON_CAN_SUFFIXES:
        return _read_python_can(p, source)
    if suffix not in (".csv", ".asc") and not compressed:
        buf = p.read_bytes()
        fast = parse_clean_log(buf, source)
        if fast is not None:
            return fast
        return read_candump_text(buf.decode("utf-8", "replace"), source=source,
                                 timestamps=timestamps)
    with _open_text(p, compressed) as f:
        if suffix == ".asc":
            return read_asc_lines(f, source)
        if suffix == ".csv":
            return _read_csv(f, source)
        return read_candump_text(f.read(), source=source, timestamps=timestamps)


_PART_RE = re.compile(r"_(\d{4}-\d{2}-\d{2}T\d{6})_#(\d+)$")


def rotated_parts(path: str | os.PathLike[str]) -> list[Path]:
    """The files of a size-rotated recording in time order, the current one last.

    :class:`can.SizedRotatingLogger` renames full parts to
    ``<stem>_<YYYY-mm-ddTHHMMSS>_#<n><suffix>`` beside the file it keeps writing.
    """
    p = Path(path)
    suffix = "".join(p.suffixes[-2:]) if p.suffix.lower() == ".gz" else p.suffix
    stem = p.name[: len(p.name) - len(suffix)] if suffix else p.name
    stem = stem.split(".")[0]
    parts = []
    for candidate in p.parent.glob(f"{stem}_*{suffix}"):
        name = candidate.name[: len(candidate.name) - len(suffix)] if suffix else candidate.name
        m = _PART_RE.search(name)
        if m is not None and name[: m.start()] == stem:
            parts.append((int(m.group(2)), m.group(1), candidate))
    ordered = [c for _, _, c in sorted(parts)]
    if p.exists():
        ordered.append(p)
    return ordered


def require_frames(trace: Trace) -> Trace:
    """``trace`` if it holds a frame, else :class:`TraceFormatError` saying the file had
    none and why (empty, or every line unreadable: the first one is named)."""
    if len(trace):
        return trace
    if not trace.issues:
        raise TraceFormatError(f"{trace.source}: no CAN frames in it (empty trace)")
    first = trace.issues[0]
    what = ("binary data" if _BINARY.search(first.text)
            else f"{first.reason}: {printable(first.text, 60)}")
    raise TraceFormatError(
        f"{trace.source}: no CAN frames read, {len(trace.issues)} unreadable lines (first: "
        f"line {first.line}: {what}); is it a trace file (candump, .asc, .blf, .csv, .trc)?")


_BINARY = re.compile("[\x00-\x08\x0e-\x1f\ufffd]")


def read_traces(paths: Iterable[str | os.PathLike[str]], *, timestamps: str = "auto") -> Trace:
    """Read several files (e.g. :func:`rotated_parts`) as one trace, in the given order.

    Issue line numbers are prefixed by the file they come from.
    """
    columns = FrameColumns()
    issues: list[ParseIssue] = []
    names: list[str] = []
    fmts: list[str] = []
    has_ts = True
    for path in paths:
        part = read_trace(path, timestamps=timestamps)
        names.append(part.source)
        fmts.append(part.format)
        has_ts = has_ts and part.has_timestamps
        for i in range(len(part)):
            channel = part.channels[int(part.channel[i])] if part.channels else ""
            columns.append(float(part.t[i]), int(part.arbitration_id[i]), int(part.flags[i]),
                           int(part.direction[i]), int(part.dlc[i]), part.payload(i), channel)
        issues.extend(ParseIssue(x.line, x.reason, f"{Path(part.source).name}: {x.text}")
                      for x in part.issues)
    return columns.freeze(source=",".join(names), fmt="+".join(sorted(set(fmts))),
                          has_timestamps=has_ts, issues=issues)
