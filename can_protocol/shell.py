"""The process shell around a bus loop: SIGTERM/SIGINT stop it, the recording is closed.

Both bus processes, the controller (``firmware-py run``) and the robot emulator
(``hil-bench emulate``), run one loop until a :class:`threading.Event` is set, and may
record the bus (:func:`can_protocol.recording.open_recorder`)::

    with process_shell(record, stop) as (stop, recorder):
        run_loop(..., listener=recorder, stop=stop)
        ...                       # frames sent here (a clean exit) are still recorded

On entry the recorder is opened (``record`` given) and, in the main thread only (where
Python allows signal handlers), SIGTERM and SIGINT are made to set ``stop``, so that the
loop ends at its next check and the process leaves through its own clean-up instead of
dying in the middle of a period. On exit, however the block ends, the previous handlers
come back and then the recorder is closed.

A Ctrl-C before the loop runs (an import, the kernels loading) raises
``KeyboardInterrupt`` as usual; but Python ignores an exception raised in a finaliser
(``__del__``, which numba's compiler objects run while kernels load), printing "Exception
ignored" and going on: the interrupt would be lost and the loop would run its whole
duration. :func:`remember_interrupts` (the CLIs call it first) makes the first SIGINT
also set :data:`INTERRUPTED`, and a shell entered after it has its ``stop`` set at once.

This module imports only the standard library and :mod:`can_protocol.recording`.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from can_protocol.recording import Recorder, open_recorder

__all__ = ["INTERRUPTED", "STOP_SIGNALS", "process_shell", "remember_interrupts"]

#: The signals that stop the loop.
STOP_SIGNALS: tuple[signal.Signals, ...] = (signal.SIGTERM, signal.SIGINT)

#: Set by a SIGINT under :func:`remember_interrupts` (module docstring).
INTERRUPTED = threading.Event()


def _remember_and_raise(signum: int, frame: object) -> None:
    INTERRUPTED.set()
    raise KeyboardInterrupt


def remember_interrupts() -> Callable[[], None]:
    """From now on a SIGINT sets :data:`INTERRUPTED` and raises ``KeyboardInterrupt``
    (Python's own handler does only the latter); returns the function that puts the
    previous handler back. Nothing changes outside the main thread or where SIGINT has
    another handler than Python's default one (ignored in a background job, say)."""
    if threading.current_thread() is not threading.main_thread() \
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        return lambda: None
    INTERRUPTED.clear()
    signal.signal(signal.SIGINT, _remember_and_raise)

    def restore() -> None:
        if signal.getsignal(signal.SIGINT) is _remember_and_raise:
            signal.signal(signal.SIGINT, signal.default_int_handler)

    return restore


@contextmanager
def process_shell(record: str | Path | None = None, stop: threading.Event | None = None, *,
                  max_bytes: int | None = None
                  ) -> Iterator[tuple[threading.Event, Recorder | None]]:
    """Open the recording, route the stop signals to ``stop``; undo both on exit.

    record : trace file (its suffix picks the format), None = no recording;
    stop : the loop's stop event, None = a new one; max_bytes : rotate the recording at
    this size (:func:`~can_protocol.recording.open_recorder`). Yields ``(stop, recorder)``.
    """
    stop = stop or threading.Event()
    if INTERRUPTED.is_set():
        stop.set()              # a Ctrl-C during start-up that a finaliser swallowed
    recorder = open_recorder(record, max_bytes=max_bytes) if record is not None else None
    previous = {}
    try:
        if threading.current_thread() is threading.main_thread():
            for sig in STOP_SIGNALS:
                previous[sig] = signal.signal(sig, lambda *_: stop.set())
        yield stop, recorder
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if recorder is not None:
            recorder.stop()
