"""The live bridge in a process of its own, fed from another process's bus tap.

In a process that runs the controller itself (``hil-bench demo --realtime --foxglove``)
the bridge must never delay the loop that hands it the frames. A thread would share
the interpreter's lock with the loop, and a thread at a lower CPU priority that is
preempted while it holds the lock stalls every other thread of the process (on a loaded
machine that is milliseconds: the loop's sensor frames went stale in a test run). So
:class:`BridgeProcess` starts the bridge as another process, as ``firmware-py bridge``
is on the robot: the same :class:`~firmware_py.foxglove.bridge.Bridge`, at niceness
``nice`` (the console's 10), fed through a pipe. The tap's part,
:meth:`~BridgeProcess.on_message_received`, packs the frame into one record of at most
``PIPE_BUF`` bytes and writes it to the pipe's non-blocking end: a write of that size
is whole or fails at once, so the tap never waits; a frame the pipe (:data:`PIPE_BYTES`)
has no room for is dropped and counted (:attr:`BridgeProcess.dropped`).
"""

from __future__ import annotations

import contextlib
import fcntl
import multiprocessing
import os
import struct
from typing import Any

import can

from firmware_py.foxglove.setup import Setup

__all__ = ["BridgeProcess", "PIPE_BYTES"]

#: the pipe's size asked for (an unprivileged process may have 1 MiB): about 40 000
#: frames, 10 s of the 500 Hz bus, before a frame is dropped
PIPE_BYTES = 1 << 20

# record: length of what follows, stamp, id, flags, dlc, then the payload
_HEAD = struct.Struct("<HdIBB")
_EXT, _REMOTE, _ERROR, _FD, _BRS, _ESI, _RX = (1 << k for k in range(7))
_START_S = 60.0             # the child imports the SDK and starts the server within this


def _flags(msg: can.Message) -> int:
    return ((_EXT if msg.is_extended_id else 0) | (_REMOTE if msg.is_remote_frame else 0)
            | (_ERROR if msg.is_error_frame else 0) | (_FD if msg.is_fd else 0)
            | (_BRS if msg.bitrate_switch else 0) | (_ESI if msg.error_state_indicator else 0)
            | (_RX if msg.is_rx else 0))


class BridgeProcess(can.Listener):
    """A :class:`~firmware_py.foxglove.bridge.Bridge` in a child process at niceness
    ``nice``, fed frame by frame through a pipe.

    Parameters
    ----------
    host, port : where the server listens (port 0: any free port, :attr:`port`);
    setup : node ids, drives and sizes; nice : the child's niceness (0: unchanged).

    Raises
    ------
    OSError
        The server could not start (the child's error in the message).
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 8765, setup: Setup | None = None,
                 *, nice: int = 10) -> None:
        self.dropped = 0
        self.sent = 0
        self.frames = 0             # frames the child converted and served (at stop)
        ctx = multiprocessing.get_context("spawn")      # no copy of this process's threads
        # the frames' pipe (written with os.write on its descriptor: records, not pickles)
        # and the child's answers
        frames_in, self._out = ctx.Pipe(duplex=False)
        self._conn, child_conn = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, name="foxglove-bridge", daemon=True,
                                 args=(frames_in, child_conn, host, port, setup, nice))
        self._proc.start()
        frames_in.close()
        child_conn.close()
        self._fd = self._out.fileno()
        os.set_blocking(self._fd, False)
        with contextlib.suppress(OSError):      # Linux: room for seconds of bus frames
            fcntl.fcntl(self._fd, fcntl.F_SETPIPE_SZ, PIPE_BYTES)
        reply = self._conn.recv() if self._conn.poll(_START_S) else ("error", "no answer")
        if reply[0] != "port":
            self._close()
            raise OSError(f"cannot serve on {host}:{port}: {reply[1]}")
        self.port: int = reply[1]

    def on_message_received(self, msg: can.Message) -> None:
        data = bytes(msg.data)
        record = _HEAD.pack(_HEAD.size - 2 + len(data), msg.timestamp, msg.arbitration_id,
                            _flags(msg), msg.dlc) + data
        try:
            os.write(self._fd, record)
        except (BlockingIOError, BrokenPipeError):
            self.dropped += 1
            return
        self.sent += 1

    def stop(self, timeout: float = 10.0) -> None:
        """Close the pipe: the child serves what is in it, stops its server and reports
        the frames it served (:attr:`frames`)."""
        if self._fd < 0:
            return
        self._out.close()
        self._fd = -1
        if self._conn.poll(timeout):
            reply = self._conn.recv()
            if reply[0] == "served":
                self.frames = reply[1]
        self._close()

    def _close(self) -> None:
        if self._fd >= 0:
            self._out.close()
            self._fd = -1
        self._proc.join(5.0)
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(5.0)
        self._conn.close()


def _serve(frames_in: Any, conn: Any, host: str, port: int, setup: Setup | None,
           nice: int) -> None:
    """The child: lower its priority, start the server, serve the pipe's frames until
    the parent closes it."""
    from can_protocol.hardening import lower_priority
    from firmware_py.foxglove.bridge import Bridge

    try:
        lower_priority(nice)        # before the server's threads start: they inherit it
        bridge = Bridge(host, port, setup)
    except Exception as exc:  # noqa: BLE001 - the parent raises it
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
        return
    conn.send(("port", bridge.port))
    read_fd = frames_in.fileno()
    feed, head, message = bridge.on_message_received, _HEAD, can.Message
    buf = b""
    try:
        while chunk := os.read(read_fd, 1 << 16):
            buf += chunk
            at = 0
            while len(buf) - at >= head.size:
                size, t, fid, f, dlc = head.unpack_from(buf, at)
                end = at + 2 + size
                if end > len(buf):
                    break
                feed(message(timestamp=t, arbitration_id=fid, is_extended_id=bool(f & _EXT),
                             is_remote_frame=bool(f & _REMOTE), is_error_frame=bool(f & _ERROR),
                             is_fd=bool(f & _FD), bitrate_switch=bool(f & _BRS),
                             error_state_indicator=bool(f & _ESI), is_rx=bool(f & _RX),
                             dlc=dlc, data=buf[at + head.size:end], check=False))
                at = end
            buf = buf[at:]
    finally:
        bridge.stop()
        conn.send(("served", bridge.frames))
