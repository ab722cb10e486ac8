"""Vector ASC traces through python-can's :class:`can.ASCReader`, without losing lines quietly.

python-can's reader passes over every line that does not look like a frame to it (its
``__iter__`` ``continue`` s on anything its message pattern does not match, and on a
channel that is not a number) and gives no sign of it; a line that looks like a frame
but does not parse raises out of the iterator and ends the reading; and a data field
shorter than its DLC yields a frame with the bytes there are.  Here the reader is fed
the file line by line, so every line is accounted for:

* a frame: kept (a data field shorter than the DLC is reported ``truncated`` and left
  out, as the candump reader does);
* a line of the ASC format that carries no frame: passed over (blank, ``date``,
  ``base``, ``internal events logged``, ``//`` comments, ``Begin Triggerblock``,
  ``End TriggerBlock``, ``Start of measurement``, bus ``Statistic:``, chip ``Status:``
  and ``J1939TP`` lines);
* anything else the reader passed over: an ``unrecognised`` :class:`ParseIssue` with
  its line number and text;
* a line the reader failed on: ``bad_hex`` (a number that does not parse),
  ``truncated`` (fields missing) or ``unrecognised``, and the reading goes on after it
  with a fresh reader (same number base, timestamps still relative to the measurement
  start, as :class:`can.LogReader` reads them).
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Iterator

import can

from hil_bench.trace.frames import FrameColumns, ParseIssue, Trace

__all__ = ["read_asc_lines"]

# Lines of the ASC format without a frame, which python-can rightly passes over.
_NOT_A_FRAME = re.compile(
    r"""\s*(?:
        $
      | //
      | date\s | base\s | (?:no\s+)?internal\s+events\s+logged
      | begin\s+triggerblock\b | end\s+triggerblock\b
      | \d+\.\d+\s+(?:canfd\s+)?start\s+of\s+measurement\b
      | \d+\.\d+\s+\d+\s+statistic:
      | \d+\.\d+\s+can\s+\d+\s+status:
      | \d+\.\d+\s+\d+\s+j1939tp\b
    )""", re.IGNORECASE | re.VERBOSE)

# What python-can's reader reads before the body: a header ending at this line.
_END_OF_HEADER = "internal events logged\n"


def _short(line: str) -> str:
    line = line.rstrip("\r\n")
    return line if len(line) <= 120 else line[:117] + "..."


class _NumberedLines:
    """The file for :class:`can.ASCReader`: hands out lines and keeps the ones since the
    last :meth:`take` with their 1-based numbers.  ``inject`` puts a line in front that
    is neither numbered nor kept (a header for a reader that resumes mid-file)."""

    def __init__(self, lines: Iterable[str]) -> None:
        self._lines: Iterator[str] = iter(lines)
        self._injected: list[str] = []
        self.number = 0
        self._since: list[tuple[int, str]] = []

    def __iter__(self) -> _NumberedLines:
        return self

    def __next__(self) -> str:
        if self._injected:
            return self._injected.pop()
        line = next(self._lines)
        self.number += 1
        self._since.append((self.number, line))
        return line

    def inject(self, line: str) -> None:
        self._injected.append(line)

    def take(self) -> list[tuple[int, str]]:
        since, self._since = self._since, []
        return since

    def close(self) -> None:
        """The reader closes its file when it ends; the caller owns the real one."""


def _passed_over(lines: list[tuple[int, str]], issues: list[ParseIssue]) -> None:
    for number, line in lines:
        if _NOT_A_FRAME.match(line) is None:
            issues.append(ParseIssue(number, "unrecognised", _short(line)))


def _failure_reason(exc: Exception) -> str:
    text = str(exc)
    if isinstance(exc, ValueError) and "invalid literal for int()" in text:
        return "bad_hex"
    if isinstance(exc, IndexError) or "not enough values to unpack" in text:
        return "truncated"
    return "unrecognised"


def read_asc_lines(lines: Iterable[str], source: str = "") -> Trace:
    """Read the lines of an ASC file (an open text file will do) into a :class:`Trace`.

    Frames are those of :class:`can.ASCReader`; every other line is passed over when the
    format defines it and reported in ``trace.issues`` when not (see the module text).
    """
    columns = FrameColumns()
    issues: list[ParseIssue] = []
    feed = _NumberedLines(lines)
    base = "hex"
    while True:
        reader = can.ASCReader(feed, base=base)
        try:
            for msg in reader:
                consumed = feed.take()
                number, line = consumed[-1]  # the frame's own line: the reader yields at once
                _passed_over(consumed[:-1], issues)
                if not (msg.is_remote_frame or msg.is_error_frame) and len(msg.data) < msg.dlc:
                    issues.append(ParseIssue(number, "truncated", _short(line)))
                    continue
                columns.append_message(msg)
        except Exception as exc:  # the reader's iterator is spent: resume after the line
            consumed = feed.take()
            if not consumed:
                issues.append(ParseIssue(feed.number, "unrecognised",
                                         _short(f"{type(exc).__name__}: {exc}")))
                break
            number, line = consumed[-1]
            _passed_over(consumed[:-1], issues)
            issues.append(ParseIssue(number, _failure_reason(exc), _short(line)))
            base = reader.base
            feed.inject(_END_OF_HEADER)
            continue
        _passed_over(feed.take(), issues)
        break
    return columns.freeze(source=source, fmt="asc", issues=issues)
