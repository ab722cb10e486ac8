"""The live bridge on a thread of its own, fed from a process's bus tap.

In a process that runs the controller itself (``hil-bench demo --realtime --foxglove``)
the bridge must never delay the loop that hands it the frames: :class:`BridgeThread`
is a python-can listener whose :meth:`~BridgeThread.on_message_received` only appends
the frame to a bounded queue (a ``collections.deque``: appending never blocks and
takes no lock of ours) and counts it as dropped when the queue is full. The bridge's
own thread lowers its CPU priority (Linux keeps a niceness per thread) before it
starts the WebSocket server, whose threads inherit it, then converts and serves the
queued frames in batches, waking every :data:`POLL_S`. Its Python work still needs
the interpreter's lock: the interpreter hands the lock over at its switch interval
(0.2 ms while the real-time demo runs), so the loop waits at most that long for it.
"""

from __future__ import annotations

import collections
import os
import threading

import can

from firmware_py.foxglove.bridge import Bridge
from firmware_py.foxglove.setup import Setup

__all__ = ["BridgeThread", "POLL_S"]

#: how often the bridge's thread looks at its queue [s]
POLL_S = 0.01


class BridgeThread(can.Listener):
    """A :class:`~firmware_py.foxglove.bridge.Bridge` fed through a queue, on its own
    thread at niceness ``nice``.

    Parameters
    ----------
    host, port : where the server listens (port 0: any free port, :attr:`port`);
    setup : node ids, drives and sizes; nice : the thread's niceness (0: unchanged);
    maxsize : frames queued at most (beyond it a frame is dropped and counted).

    Raises
    ------
    OSError
        The server could not start (the SDK's error in the message).
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 8765, setup: Setup | None = None,
                 *, nice: int = 10, maxsize: int = 50000) -> None:
        self.maxsize = maxsize
        self.dropped = 0
        self.queued = 0
        self._queue: collections.deque[can.Message] = collections.deque()
        self._stop = threading.Event()
        self._ready = threading.Event()
        self._failed: BaseException | None = None
        self.bridge: Bridge | None = None
        self._thread = threading.Thread(target=self._run, args=(host, port, setup, nice),
                                        name="foxglove-bridge", daemon=True)
        self._thread.start()
        self._ready.wait()
        if self._failed is not None:
            self._thread.join()
            raise OSError(f"cannot serve on {host}:{port}: {self._failed}") from self._failed

    @property
    def port(self) -> int:
        """The port the server listens on."""
        assert self.bridge is not None
        return self.bridge.port

    @property
    def frames(self) -> int:
        """Frames converted and served so far."""
        return self.bridge.frames if self.bridge is not None else 0

    def on_message_received(self, msg: can.Message) -> None:
        if len(self._queue) >= self.maxsize:
            self.dropped += 1
            return
        self.queued += 1
        self._queue.append(msg)

    def _run(self, host: str, port: int, setup: Setup | None, nice: int) -> None:
        try:
            if nice > 0:
                tid = threading.get_native_id()
                os.setpriority(os.PRIO_PROCESS, tid, max(nice, os.getpriority(
                    os.PRIO_PROCESS, tid)))
            self.bridge = Bridge(host, port, setup)
        except Exception as exc:  # noqa: BLE001 - reported by the constructor
            self._failed = exc
            self._ready.set()
            return
        self._ready.set()
        queue, feed = self._queue, self.bridge.on_message_received
        try:
            while True:
                stopping = self._stop.wait(POLL_S)
                while queue:
                    feed(queue.popleft())
                if stopping:
                    return
        finally:
            self.bridge.stop()

    def stop(self, timeout: float = 5.0) -> None:
        """Serve what is queued, then stop the server (its clients see the channels go)."""
        self._stop.set()
        self._thread.join(timeout)
