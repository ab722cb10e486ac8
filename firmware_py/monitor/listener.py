"""Feeding the model from the bus reader's thread, and from a recorded trace.

:class:`ModelListener` is a python-can listener: a :class:`can.Notifier` thread calls it
for every frame and it feeds the :class:`~firmware_py.monitor.model.BusModel` under a
lock. The screen takes :meth:`ModelListener.snapshot` under the same lock, which holds
it only to copy; the reader never waits for the screen, so a slow terminal skips screen
updates and the reader keeps every frame. :class:`TraceFeeder` plays a recorded trace
(any python-can log format) into the listener at its own speed.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from pathlib import Path

import can

from firmware_py.monitor.model import BusModel, Snapshot

__all__ = ["ModelListener", "TraceFeeder"]

_BATCH_S = 1e-3


class ModelListener(can.Listener):
    """Thread-safe entry of frames into a model."""

    def __init__(self, model: BusModel, clock: Callable[[], float] = time.monotonic) -> None:
        self.model = model
        self.clock = clock
        self.lock = threading.Lock()
        self.error: BaseException | None = None

    def on_message_received(self, msg: can.Message) -> None:
        wall = self.clock()
        with self.lock:
            self.model.feed(msg, wall)

    def on_error(self, exc: Exception) -> None:
        self.error = exc

    def snapshot(self) -> Snapshot:
        wall = self.clock()
        with self.lock:
            return self.model.snapshot(wall)

    def command_sent(self, command: str) -> None:
        wall = self.clock()
        with self.lock:
            self.model.command_sent(command, wall)


class TraceFeeder:
    """Plays ``path`` into ``listener`` in a thread, with the recorded spacing
    (``speed`` 2 plays twice as fast); :attr:`done` is set at the end."""

    def __init__(self, path: str | Path, listener: can.Listener, speed: float = 1.0) -> None:
        if speed <= 0:
            raise ValueError(f"speed must be positive, got {speed!r}")
        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"trace {self.path} does not exist")
        self.listener = listener
        self.speed = speed
        self.sent = 0
        self.done = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="trace-feeder", daemon=True)

    def start(self) -> TraceFeeder:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)

    def _run(self) -> None:
        try:
            with can.LogReader(str(self.path)) as reader:
                t0 = w0 = None
                for msg in reader:
                    if self._stop.is_set():
                        return
                    if t0 is None:
                        t0, w0 = msg.timestamp, time.perf_counter()
                    delay = w0 + (msg.timestamp - t0) / self.speed - time.perf_counter()
                    # frames due within a millisecond go together: one wake-up per
                    # control period of a 500 Hz trace instead of one per frame
                    if delay > _BATCH_S and self._stop.wait(delay):
                        return
                    self.listener.on_message_received(msg)
                    self.sent += 1
        except Exception as exc:  # noqa: BLE001 - shown on the console, not lost
            self.listener.on_error(exc)
        finally:
            self.done.set()
