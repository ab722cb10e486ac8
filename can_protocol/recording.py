"""Bus recording on python-can's trace writers, safe against signals and faults.

:func:`open_recorder` returns a :class:`can.Listener`: attach it to a
:class:`can.Notifier` (received frames) and call ``on_message_received`` for the
frames a process sends itself (with ``is_rx=False``).  The file format follows the
suffix, as in ``python -m can.logger``:

========  =========================================  ==============================
suffix    writer                                     tail on ``SIGKILL``
========  =========================================  ==============================
``.log``  :class:`can.CanutilsLogWriter` (candump -L)  none lost (flushed per frame)
``.asc``  :class:`can.ASCWriter`                      none lost (flushed per frame)
``.csv``  :class:`can.CSVWriter`                      none lost (flushed per frame)
``.blf``  :class:`can.BLFWriter`                      up to one compressed container
========  =========================================  ==============================

A path without a suffix gets ``.log``.  ``max_bytes`` rotates by size through
:class:`can.SizedRotatingLogger`: the current file keeps the given name and full
parts are renamed ``<stem>_<YYYY-mm-ddTHHMMSS>_#<n>.<suffix>``.  The command lines'
``--record-max-bytes`` reads sizes such as ``10M`` with :func:`size_argument`.

Text formats are flushed to the operating system after every frame, so a process
that dies in any way (even ``SIGKILL``) leaves every frame it logged on disk.  On
``SIGTERM``/``SIGINT`` whose previous disposition would end the process, every open
recorder is closed (BLF then writes its last container and its header) before the
signal takes its usual effect; when the process has its own handler, recorders are
flushed and the handler runs (the process closes them on its way out, an
``atexit`` hook closes any left open).  An error reported by the notifier thread
(``on_error``) flushes too.

This module imports only python-can and the standard library.
"""

from __future__ import annotations

import argparse
import atexit
import copy
import logging
import os
import re
import signal
import threading
import weakref
from pathlib import Path
from types import FrameType
from typing import Any

import can
from can.util import channel2int

from can_protocol.outputs import OutputPathError, check_output_file

__all__ = ["Recorder", "RecordingError", "open_recorder", "parse_size", "size_argument",
           "recording_target",
           "SUPPORTED_SUFFIXES", "MIN_ROTATION_BYTES"]

log = logging.getLogger(__name__)

#: Suffixes :func:`open_recorder` accepts (lower case).
SUPPORTED_SUFFIXES: tuple[str, ...] = (".log", ".asc", ".blf", ".csv")
_TEXT_SUFFIXES = (".log", ".asc", ".csv")
_HANDLED_SIGNALS = (signal.SIGTERM, signal.SIGINT)
# BLF stores a frame's channel as a 16-bit number, 1-based, which python-can's writer takes
# from the channel name's trailing digits ("vcan3" -> 4, "hil-af612796" -> 612797)
_BLF_CHANNEL_MAX = 0xFFFF - 1

#: Smallest rotation size the command lines accept: below it a part would hold only a
#: few dozen frames and a run would leave thousands of files.
MIN_ROTATION_BYTES = 1024
_SIZE_RE = re.compile(r"\s*(\d+)\s*(?:([kmgt])(ib|b)?|b)?\s*", re.IGNORECASE)
_SIZE_POWER = {"": 0, "k": 1, "m": 2, "g": 3, "t": 4}


def _blf_channel(msg: can.Message) -> can.Message:
    """``msg``, or for a channel whose number does not fit BLF's 16-bit field (a name that
    ends in many digits, such as a generated virtual channel's) a copy on the writer's
    default channel, which python-can's writer would otherwise fail on."""
    number = channel2int(msg.channel)
    if number is None or 0 <= number <= _BLF_CHANNEL_MAX:
        return msg
    out = copy.copy(msg)
    out.channel = None
    return out


class RecordingError(ValueError):
    """A recording cannot be opened as asked (unknown suffix, bad size)."""


class Recorder(can.Listener):
    """A thread-safe trace writer; build it with :func:`open_recorder`.

    Attributes
    ----------
    path : pathlib.Path
        The file written (the current part when rotating).
    frames : int
        Frames written so far.
    dropped : int
        Frames offered after :meth:`stop` (not written).
    """

    def __init__(self, path: Path, max_bytes: int | None) -> None:
        self.path = path
        self.suffix = path.suffix.lower()
        self.frames = 0
        self.dropped = 0
        self._lock = threading.RLock()
        self._closed = False
        if max_bytes:
            self._writer: Any = can.SizedRotatingLogger(str(path), max_bytes=max_bytes)
        else:
            self._writer = can.Logger(str(path))
        self._text = self.suffix in _TEXT_SUFFIXES
        self._blf = self.suffix == ".blf"

    @property
    def closed(self) -> bool:
        """True once :meth:`stop` has run."""
        return self._closed

    @property
    def rollover_count(self) -> int:
        """Number of size rotations so far (0 without ``max_bytes``)."""
        return int(getattr(self._writer, "rollover_count", 0))

    def _file(self) -> Any:
        writer = getattr(self._writer, "writer", self._writer)  # rotating logger wraps one
        return getattr(writer, "file", None)

    def on_message_received(self, msg: can.Message) -> None:
        """Write one frame (and flush it for text formats)."""
        with self._lock:
            if self._closed:
                self.dropped += 1
                return
            if self._blf:
                msg = _blf_channel(msg)
            try:
                self._writer.on_message_received(msg)
                if self._text:
                    self._file().flush()
            except ValueError:
                # A signal handler closed the file while this frame was in flight.
                if not self._closed:
                    raise
                self.dropped += 1
                return
            self.frames += 1

    def flush(self) -> None:
        """Push buffered frames to the operating system (BLF: the open container)."""
        with self._lock:
            if self._closed:
                return
            writer = getattr(self._writer, "writer", self._writer)
            if self.suffix == ".blf" and hasattr(writer, "_flush"):
                writer._flush()  # python-can has no public partial flush for BLF
            file = self._file()
            if file is not None and not file.closed:
                file.flush()
                try:
                    os.fsync(file.fileno())
                except (OSError, ValueError, AttributeError):
                    pass  # gzip/odd file objects: the flush above is what matters

    def on_error(self, exc: Exception) -> None:
        """Called by :class:`can.Notifier` on a bus error: keep what was logged."""
        log.warning("bus error while recording to %s: %s", self.path, exc)
        self.flush()

    def stop(self) -> None:
        """Flush and close the file; later frames are counted in :attr:`dropped`."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                self._writer.stop()
            finally:
                _GUARD.forget(self)

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


class _SignalGuard:
    """Closes or flushes open recorders on SIGTERM/SIGINT and at interpreter exit."""

    def __init__(self) -> None:
        self._recorders: weakref.WeakSet[Recorder] = weakref.WeakSet()
        self._previous: dict[int, Any] = {}
        self._lock = threading.Lock()
        # one bound method, kept: each ``self._handle`` access makes a new object, and
        # the identity tests below must recognise the handler this guard installed
        self._handler = self._handle
        atexit.register(self.close_all)

    def track(self, recorder: Recorder) -> None:
        with self._lock:
            self._recorders.add(recorder)
            if threading.current_thread() is not threading.main_thread():
                log.debug("recorder opened off the main thread: no signal handlers installed")
                return
            for signum in _HANDLED_SIGNALS:
                current = signal.getsignal(signum)
                if current is not self._handler:
                    self._previous[signum] = current
                    signal.signal(signum, self._handler)

    def forget(self, recorder: Recorder) -> None:
        with self._lock:
            self._recorders.discard(recorder)
            if self._recorders or threading.current_thread() is not threading.main_thread():
                return
            for signum, previous in list(self._previous.items()):
                if signal.getsignal(signum) is self._handler:
                    signal.signal(signum, previous)
                del self._previous[signum]

    def close_all(self) -> None:
        for recorder in list(self._recorders):
            try:
                recorder.stop()
            except Exception:  # closing the others matters more
                log.exception("closing recorder %s failed", recorder.path)

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        previous = self._previous.get(signum, signal.SIG_DFL)
        if callable(previous):
            # The process (or Python's KeyboardInterrupt) handles the shutdown and will
            # still log its last frames (zero torque): flush now, it closes later.
            for recorder in list(self._recorders):
                recorder.flush()
            previous(signum, frame)
            return
        self.close_all()
        if previous == signal.SIG_IGN:
            return
        signal.signal(signum, signal.SIG_DFL)
        os.kill(os.getpid(), signum)


_GUARD = _SignalGuard()


def parse_size(text: str) -> int:
    """A byte count: ``50000000`` (or ``50000000B``), ``10K``/``10M``/``1G``/``1T`` (powers
    of 1024, as ``split -b``), ``10KiB``/``10MiB`` (the same) or ``10KB``/``10MB``/``1GB``
    (powers of 1000); case and a blank before the unit do not matter.

    Raises
    ------
    RecordingError
        Not a count of that form, or zero.

    >>> parse_size("10M"), parse_size("10MB"), parse_size("4096")
    (10485760, 10000000, 4096)
    """
    m = _SIZE_RE.fullmatch(text)
    if m is None:
        raise RecordingError(f"not a size: {text!r} (bytes, or a number with K, M, G, T; "
                             "e.g. 50000000, 10M, 1G, 500KB)")
    digits, unit, tail = m.group(1), (m.group(2) or "").lower(), (m.group(3) or "").lower()
    base = 1000 if tail == "b" else 1024  # 10MB is decimal, 10M and 10MiB binary
    value = int(digits) * base ** _SIZE_POWER[unit]
    if value <= 0:
        raise RecordingError(f"size must be positive, got {text!r}")
    return value


def size_argument(text: str) -> int:
    """``argparse`` type of ``--record-max-bytes``: :func:`parse_size`, at least
    :data:`MIN_ROTATION_BYTES`; a bad value is an ``argparse`` usage error."""
    try:
        value = parse_size(text)
    except RecordingError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    if value < MIN_ROTATION_BYTES:
        raise argparse.ArgumentTypeError(
            f"{text!r} is below the smallest rotation size, {MIN_ROTATION_BYTES} bytes")
    return value


def recording_target(path: str | os.PathLike[str]) -> Path:
    """The file a recording to ``path`` writes (``.log`` when there is no suffix), checked:
    a supported suffix and an existing folder (:mod:`can_protocol.outputs`); else
    :class:`RecordingError`. Nothing is created."""
    target = Path(path)
    if not target.suffix:
        target = target.with_suffix(".log")
    suffix = target.suffix.lower()
    if suffix not in SUPPORTED_SUFFIXES:
        raise RecordingError(
            f"cannot record to {str(target)!r}: unknown suffix {suffix!r} "
            f"(supported: {', '.join(SUPPORTED_SUFFIXES)})"
        )
    try:
        return check_output_file(target)
    except OutputPathError as exc:
        raise RecordingError(str(exc)) from None


def open_recorder(path: str | os.PathLike[str], max_bytes: int | None = None) -> Recorder:
    """Open a trace file for all bus traffic; the format follows the suffix.

    Parameters
    ----------
    path : str or path-like
        ``.log`` (candump -L, the default when there is no suffix), ``.asc``,
        ``.blf`` or ``.csv``.  Its folder must exist (:mod:`can_protocol.outputs`).
    max_bytes : int, optional
        Rotate to a new file when the current one reaches this size (bytes).

    Returns
    -------
    Recorder
        A :class:`can.Listener`; call ``stop()`` (or use ``with``) to close it.

    Raises
    ------
    RecordingError
        Unknown suffix, a non-positive ``max_bytes``, or no such folder.

    Examples
    --------
    >>> import can, tempfile, pathlib
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> with open_recorder(folder / "run.log") as rec:
    ...     rec.on_message_received(can.Message(timestamp=1.0, arbitration_id=0x10,
    ...                                    is_extended_id=False, data=b"\\x01"))
    >>> (folder / "run.log").read_text()
    '(1.000000) vcan0 010#01 R\\n'
    """
    target = recording_target(path)
    if max_bytes is not None and max_bytes <= 0:
        raise RecordingError(f"max_bytes must be positive, got {max_bytes}")
    recorder = Recorder(target, max_bytes)
    _GUARD.track(recorder)
    return recorder
