"""A fork server: one interpreter imports the heavy modules once, then forks a process per
command (a console script's ``main(argv)``), each with its own output and exit status.

In the QEMU guest under software emulation an interpreter start that imports the
controller's or the emulator's stack costs 30-50 s (unmarshalling some 1500 modules and
reading them over 9p); a fork of a process that has them imported costs a fraction of a
second. The children are ordinary separate processes: they talk over SocketCAN as the
console scripts do, get their own standard streams and exit status, and take signals
(:meth:`Child.send_signal` is :func:`os.kill`).

Server side: :func:`start` (in a process with no threads yet: it forks the server off),
which binds a Unix socket and imports ``preload`` in the server. Client side:
:func:`spawn` (``subprocess.Popen``'s arguments that matter here) returns a
:class:`Child`; without a server (``$VMCAN_FORKSERVER`` unset) it is ``subprocess.Popen``.

The request: one JSON line (argv, cwd) with the child's stdin, stdout and stderr passed as
file descriptors (``SCM_RIGHTS``); the reply: a line with the pid, then, when the child
has ended, a line with its status (``Popen.returncode``'s convention: ``-N`` for a signal).
"""

from __future__ import annotations

import atexit
import importlib
import io
import json
import os
import select
import signal
import socket
import subprocess
import sys
import threading
import time
import traceback
from collections.abc import Callable, Sequence
from importlib.metadata import entry_points

__all__ = ["ENV", "Child", "start", "spawn", "console_script", "run_preload", "run_preloads"]

#: the environment variable naming the server's socket
ENV = "VMCAN_FORKSERVER"

def console_script(name: str) -> Callable[[Sequence[str] | None], int]:
    """The entry point (``main``) of an installed console script, e.g. ``firmware-py``."""
    found = [ep for ep in entry_points(group="console_scripts") if ep.name == name]
    if not found:
        raise LookupError(f"no console script {name!r}")
    return found[0].load()


# -- server --------------------------------------------------------------------------------

def start(path: str, preload: Sequence[str] = ()) -> int:
    """Fork the server off this process, listening on ``path``; return its pid.

    The socket listens before this returns, so requests can be sent at once: they are
    answered once ``preload`` (module names, or ``module:function`` for a warm-up to call
    too: :func:`run_preload`; one that fails is reported and skipped) is imported. Call it
    before this process starts any thread."""
    if os.path.exists(path):
        os.unlink(path)
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    listener.bind(path)
    listener.listen(64)
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid:
        listener.close()
        return pid
    code = 1
    try:
        _serve(listener, preload)
        code = 0
    except BaseException:  # noqa: BLE001 - the server must never return into the caller
        traceback.print_exc()
    finally:
        os._exit(code)


def run_preload(name: str) -> None:
    """Import one entry of a preload list: ``module``, or ``module:function``, which is
    also called (work every child would otherwise repeat, done once in the server)."""
    module, _, function = name.partition(":")
    loaded = importlib.import_module(module)
    if function:
        getattr(loaded, function)()


def run_preloads(names: Sequence[str]) -> list[str]:
    """:func:`run_preload` of each of ``names``, in order; the ones that failed, with why
    (a child that needs one imports it itself and reports it)."""
    failed = []
    for name in names:
        try:
            run_preload(name)
        except Exception as exc:  # noqa: BLE001 - reported, not fatal
            failed.append(f"{name} ({type(exc).__name__}: {exc})")
    return failed


def _serve(listener: socket.socket, preload: Sequence[str]) -> None:
    # the handlers a fresh interpreter starts with, restored in every child
    initial = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGPIPE,
                                                signal.SIGCHLD, signal.SIGHUP)}
    signal.signal(signal.SIGINT, signal.SIG_IGN)    # the batch's Ctrl-C is for the batch
    t0 = time.monotonic()
    failed = run_preloads(preload)
    print(f"forkserver: {len(sys.modules)} modules imported in {time.monotonic() - t0:.1f} s"
          + (f"; not importable: {', '.join(failed)}" if failed else ""), flush=True)
    wake_r, wake_w = os.pipe()
    os.set_blocking(wake_w, False)
    signal.set_wakeup_fd(wake_w)
    signal.signal(signal.SIGCHLD, lambda *_: None)
    children: dict[int, socket.socket] = {}
    while True:
        ready, _, _ = select.select([listener, wake_r], [], [])
        if wake_r in ready:
            os.read(wake_r, 4096)
            _reap(children)
        if listener in ready:
            conn, _ = listener.accept()
            try:
                pid = _fork_child(conn, listener, (wake_r, wake_w), children, initial)
            except Exception:  # noqa: BLE001 - a bad request fails that request only
                conn.sendall(json.dumps({"error": traceback.format_exc()}).encode() + b"\n")
                conn.close()
                continue
            children[pid] = conn
            conn.sendall(json.dumps({"pid": pid}).encode() + b"\n")
            _reap(children)


def _reap(children: dict[int, socket.socket]) -> None:
    while children:
        try:
            pid, status = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return
        conn = children.pop(pid, None)
        if conn is None:
            continue
        code = -os.WTERMSIG(status) if os.WIFSIGNALED(status) else os.WEXITSTATUS(status)
        try:
            conn.sendall(json.dumps({"returncode": code}).encode() + b"\n")
        except OSError:
            pass
        conn.close()


def _read_request(conn: socket.socket) -> tuple[dict, list[int]]:
    data, fds, _, _ = socket.recv_fds(conn, 1 << 16, 3)
    while not data.endswith(b"\n"):
        more = conn.recv(1 << 16)
        if not more:
            break
        data += more
    return json.loads(data), list(fds)


def _fork_child(conn, listener, wake, children, initial) -> int:
    request, fds = _read_request(conn)
    if len(fds) != 3:
        raise ValueError(f"expected 3 file descriptors, got {len(fds)}")
    main = console_script(request["argv"][0])  # resolved (and imported) in the server
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid:
        for fd in fds:
            os.close(fd)
        return pid
    code = 1
    try:
        signal.set_wakeup_fd(-1)
        for sig, handler in initial.items():
            signal.signal(sig, handler)
        for sock in (listener, conn, *children.values()):
            sock.close()
        for fd in wake:
            os.close(fd)
        for target, fd in enumerate(fds):
            os.dup2(fd, target)
            os.close(fd)
        os.chdir(request.get("cwd") or os.getcwd())
        _fresh_streams()
        sys.argv = list(request["argv"])
        code = _run(main, sys.argv[1:])
    except BaseException:  # noqa: BLE001 - reported on the child's own stderr
        os.write(2, traceback.format_exc().encode())
    finally:
        os._exit(code)


def _fresh_streams() -> None:
    """``sys.stdin``, ``sys.stdout`` and ``sys.stderr`` on descriptors 0, 1 and 2 as a fresh
    interpreter opens them (whatever the server's own were bound to)."""
    write_through = bool(getattr(sys.__stdout__, "write_through", False)
                         or os.environ.get("PYTHONUNBUFFERED"))
    streams = []
    for fd, mode, errors in ((0, "r", "strict"), (1, "w", "strict"), (2, "w", "backslashreplace")):
        raw = io.FileIO(fd, mode, closefd=False)
        buffered = io.BufferedReader(raw) if mode == "r" else io.BufferedWriter(raw)
        line = raw.isatty() or fd == 2
        streams.append(io.TextIOWrapper(buffered, errors=errors, line_buffering=line,
                                        write_through=write_through and mode == "w"))
    sys.stdin, sys.stdout, sys.stderr = streams
    sys.__stdin__, sys.__stdout__, sys.__stderr__ = streams


def _run(main: Callable[[Sequence[str] | None], int], args: list[str]) -> int:
    """``main(args)`` as the console script's wrapper runs it, then the interpreter's exit:
    non-daemon threads joined, ``atexit`` handlers, streams flushed."""
    try:
        code = main(args)
    except SystemExit as exc:
        code = exc.code
    except BaseException:  # noqa: BLE001 - as the interpreter reports an uncaught exception
        traceback.print_exc()
        code = 1
    if code is None:
        code = 0
    elif not isinstance(code, int):
        print(code, file=sys.stderr)
        code = 1
    for thread in threading.enumerate():
        if thread is not threading.main_thread() and not thread.daemon:
            thread.join()
    try:
        atexit._run_exitfuncs()
    except BaseException:  # noqa: BLE001
        traceback.print_exc()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    return code & 0xFF


# -- client --------------------------------------------------------------------------------

class Child:
    """A process forked by the server: the part of ``subprocess.Popen`` the cases use."""

    def __init__(self, conn: socket.socket, pid: int, args: list[str]) -> None:
        self._conn = conn
        self._buf = b""
        self.pid = pid
        self.args = args
        self.returncode: int | None = None

    def _poll_status(self, timeout: float | None) -> int | None:
        if self.returncode is not None:
            return self.returncode
        end = None if timeout is None else time.monotonic() + timeout
        while b"\n" not in self._buf:
            left = None if end is None else max(0.0, end - time.monotonic())
            ready, _, _ = select.select([self._conn], [], [], left)
            if not ready:
                return None
            data = self._conn.recv(4096)
            if not data:
                raise RuntimeError(f"fork server gone while pid {self.pid} was running")
            self._buf += data
        self.returncode = int(json.loads(self._buf.split(b"\n", 1)[0])["returncode"])
        self._conn.close()
        return self.returncode

    def poll(self) -> int | None:
        return self._poll_status(0.0)

    def wait(self, timeout: float | None = None) -> int:
        code = self._poll_status(timeout)
        if code is None:
            raise subprocess.TimeoutExpired(self.args, timeout)
        return code

    def send_signal(self, sig: int) -> None:
        if self.returncode is None:
            try:
                os.kill(self.pid, sig)
            except ProcessLookupError:
                pass

    def terminate(self) -> None:
        self.send_signal(signal.SIGTERM)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)


def _fd(stream, default: int, mode: int) -> tuple[int, bool]:
    """A file descriptor for a ``Popen``-style stream argument; whether it must be closed."""
    if stream is None:
        return default, False
    if stream == subprocess.DEVNULL:
        return os.open(os.devnull, mode), True
    return (stream if isinstance(stream, int) else stream.fileno()), False


def spawn(argv: Sequence[str], *, stdin=None, stdout=None, stderr=None,
          cwd: str | None = None) -> Child | subprocess.Popen:
    """Start ``argv`` (a console script and its arguments) through the fork server named
    by ``$VMCAN_FORKSERVER``, else as ``subprocess.Popen(argv, ...)``. ``stdout``,
    ``stderr`` and ``stdin`` as for ``Popen``: ``None``, a file, a descriptor,
    ``subprocess.DEVNULL``; ``stderr`` also ``subprocess.STDOUT``."""
    path = os.environ.get(ENV)
    if not path:
        return subprocess.Popen(list(argv), stdin=stdin, stdout=stdout, stderr=stderr, cwd=cwd)
    opened: list[int] = []
    fds = []
    for stream, default, mode in ((stdin, 0, os.O_RDONLY), (stdout, 1, os.O_WRONLY)):
        fd, close = _fd(stream, default, mode)
        fds.append(fd)
        if close:
            opened.append(fd)
    if stderr == subprocess.STDOUT:
        fds.append(fds[1])
    else:
        fd, close = _fd(stderr, 2, os.O_WRONLY)
        fds.append(fd)
        if close:
            opened.append(fd)
    conn = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        conn.connect(path)
        request = {"argv": list(argv), "cwd": cwd or os.getcwd()}
        socket.send_fds(conn, [json.dumps(request).encode() + b"\n"], fds)
    finally:
        for fd in opened:
            os.close(fd)
    buf = b""
    while b"\n" not in buf:
        data = conn.recv(4096)
        if not data:
            raise RuntimeError("fork server closed the connection")
        buf += data
    line, rest = buf.split(b"\n", 1)
    reply = json.loads(line)
    if "pid" not in reply:
        conn.close()
        raise RuntimeError(f"fork server refused {list(argv)}:\n{reply.get('error')}")
    child = Child(conn, int(reply["pid"]), list(argv))
    child._buf = rest
    return child
