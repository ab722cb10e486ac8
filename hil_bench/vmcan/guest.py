"""Boot the QEMU (TCG) guest once, run one command in it with vcan up, collect the result.

The guest has no network device (``-nic none``, ``-nodefaults``): its only links
to the host are the two 9p shares (host root read-only, run directory writable)
and the serial console.  One guest at a time per machine: a file lock in the cache
directory serialises concurrent callers.
"""

from __future__ import annotations

import fcntl
import os
import selectors
import signal
import subprocess
import time
from collections.abc import Sequence
from pathlib import Path

from can_protocol.hardening import int_setting
from hil_bench.vmcan.assets import GuestAssets, cache_dir, ensure_assets
from hil_bench.vmcan.initramfs import (
    HOST_TAG,
    RUN_TAG,
    S_IFDIR,
    S_IFLNK,
    S_IFREG,
    Entry,
    command_script,
    cpio_newc,
    init_script,
)
from hil_bench.vmcan.result import VcanRun, VmError
from hil_bench.vmcan.visible import interpreter_paths, paths_to_keep

__all__ = ["run_in_guest", "qemu_argv", "guest_keep_paths"]


#: The checkout this package runs from: the guest must see it even when it lives under /tmp.
_CHECKOUT = str(Path(__file__).resolve().parents[2])


def guest_keep_paths(cwd: str) -> list[str]:
    """The host directories the guest's tmpfs mounts would hide and the command needs:
    this checkout, ``cwd`` and everything this interpreter reads from
    (:func:`~hil_bench.vmcan.visible.interpreter_paths`), wherever it is installed."""
    return paths_to_keep([_CHECKOUT, str(Path(cwd).resolve()), *interpreter_paths()])


def _initramfs(assets: GuestAssets, run_dir: Path, interfaces: Sequence[str],
               keep_paths: Sequence[str] = ()) -> bytes:
    names = [m.name for m in assets.modules]
    entries = [
        Entry("bin", S_IFDIR | 0o755),
        Entry("modules", S_IFDIR | 0o755),
        Entry("bin/busybox", S_IFREG | 0o755, assets.busybox.read_bytes()),
        Entry("bin/sh", S_IFLNK | 0o777, b"busybox"),
        Entry("init", S_IFREG | 0o755,
              init_script(names, str(run_dir), interfaces,
                          keep_paths=keep_paths).encode()),
    ]
    entries += [Entry(f"modules/{m.name}", S_IFREG | 0o644, m.read_bytes()) for m in assets.modules]
    return cpio_newc(entries)


def qemu_argv(
    assets: GuestAssets,
    initrd: Path,
    run_dir: Path,
    memory_mb: int = 1024,
    cpus: int = 1,
) -> list[str]:
    """The QEMU command line: TCG, serial console on stdio, no NIC, two 9p shares."""
    return [
        str(assets.qemu),
        "-machine", "pc,accel=tcg",
        "-cpu", "max",  # numpy's baseline needs SSE4.x, absent from the default qemu64 model
        "-smp", str(cpus),
        "-m", str(memory_mb),
        "-nodefaults", "-no-user-config", "-nographic", "-no-reboot",
        "-nic", "none",
        "-serial", "stdio",
        "-monitor", "none",
        "-kernel", str(assets.kernel),
        "-initrd", str(initrd),
        "-append", "console=ttyS0 panic=-1 quiet loglevel=3 rdinit=/init",
        "-virtfs",
        f"local,path=/,mount_tag={HOST_TAG},security_model=none,readonly=on,multidevs=remap",
        "-virtfs",
        f"local,path={run_dir},mount_tag={RUN_TAG},security_model=none,multidevs=remap",
    ]


def run_in_guest(
    argv: Sequence[str],
    run_dir: Path,
    *,
    interfaces: Sequence[str] = ("vcan0",),
    env: dict[str, str] | None = None,
    cwd: str | None = None,
    timeout_s: float = 540.0,
    cpus: int | None = None,
) -> VcanRun:
    """Boot the guest, run ``argv`` in the host root (chroot) with ``interfaces`` up.

    Parameters
    ----------
    argv : the command; resolved with the PATH of ``env`` inside the guest.
    run_dir : host directory shared writable; the command finds ``$VMCAN_OUT``
        (``run_dir/out``) there for files to hand back.
    interfaces : vcan interfaces created and brought up before the command.
    env : the command's whole environment (the guest starts from an empty one).
    timeout_s : wall-clock limit for boot plus command; the guest is killed after it.
    cpus : virtual CPUs (default ``$SPHERE_HIL_VM_CPUS`` or 2: the controller and the
        emulator processes each get one; TCG runs one host thread per vCPU).

    Raises
    ------
    VmError
        the guest did not finish (timeout, no exit status); the console tail is included.
    """
    assets = ensure_assets()
    run_dir = run_dir.resolve()
    ctl = run_dir / ".vmcan"
    ctl.mkdir(parents=True, exist_ok=True)
    (run_dir / "out").mkdir(exist_ok=True)
    for stale in ("rc", "output.txt", "setup.txt"):
        (ctl / stale).unlink(missing_ok=True)
    cwd = cwd or os.getcwd()
    (ctl / "cmd.sh").write_text(command_script(argv, cwd, env or {}))
    initrd = ctl / "initrd.cpio"
    initrd.write_bytes(_initramfs(assets, run_dir, interfaces,
                                  keep_paths=guest_keep_paths(cwd)))
    cpus = cpus or int(os.environ.get("SPHERE_HIL_VM_CPUS", "2"))
    guest_nice()                                   # a bad setting fails here, not in the child
    command = qemu_argv(assets, initrd, run_dir, cpus=cpus)

    lock_path = cache_dir() / "guest.lock"
    lock_path.parent.mkdir(parents=True, exist_ok=True)
    with open(lock_path, "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # one guest at a time on this machine
        start = time.monotonic()
        console, timed_out, boot_s = _boot(command, ctl / "console.log", timeout_s)
        wall = time.monotonic() - start
    initrd.unlink(missing_ok=True)

    rc_file = ctl / "rc"
    if timed_out or not rc_file.exists():
        tail = "\n".join(console.splitlines()[-25:])
        why = f"timed out after {timeout_s:.0f} s" if timed_out else "ended without exit status"
        raise VmError(f"guest {why}; console tail:\n{tail}")
    setup = (ctl / "setup.txt").read_text(errors="replace") if (ctl / "setup.txt").exists() else ""
    return VcanRun(
        returncode=int(rc_file.read_text().strip() or "255"),
        output=(ctl / "output.txt").read_text(errors="replace"),
        out_dir=run_dir / "out",
        backend="qemu",
        wall_s=wall,
        boot_s=boot_s,
        setup=setup,
        console=console,
    )


def guest_nice() -> int:
    """The niceness QEMU runs at: ``$SPHERE_HIL_VM_NICE`` (0..19), default 0."""
    try:
        nice = int_setting("SPHERE_HIL_VM_NICE", 0, 19)
    except ValueError as exc:
        raise VmError(str(exc)) from None
    return nice or 0


def _guest_priority() -> None:
    """In the forked child, before QEMU starts: the default scheduler whatever the parent
    runs under (a parent left under SCHED_FIFO would hand it to QEMU's vCPU threads, which
    then starve every other process of a machine without real-time throttling), and the
    niceness asked for (a test run beside other work gives the guest what is left)."""
    try:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except OSError:
        pass
    nice = guest_nice()
    if nice:
        os.nice(nice)


def _boot(command: list[str], log: Path, timeout_s: float) -> tuple[str, bool, float | None]:
    """Run QEMU to completion (or kill its process group at the timeout).

    Returns the console text, whether it timed out, and the seconds from launch to
    the init's "guest up" line (host clock; ``None`` if it never appeared).
    """
    start = time.monotonic()
    deadline = start + timeout_s
    up_at: float | None = None
    chunks: list[bytes] = []
    tail = b""
    proc = subprocess.Popen(
        command, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        start_new_session=True, preexec_fn=_guest_priority,
    )
    assert proc.stdout is not None
    timed_out = False
    try:
        with selectors.DefaultSelector() as sel:
            sel.register(proc.stdout, selectors.EVENT_READ)
            while True:
                left = deadline - time.monotonic()
                if left <= 0:
                    timed_out = True
                    break
                if not sel.select(timeout=min(left, 1.0)):
                    continue
                data = os.read(proc.stdout.fileno(), 65536)
                if not data:
                    break
                chunks.append(data)
                # The serial console arrives a few bytes at a time: match on a rolling tail.
                tail = (tail + data)[-64:]
                if up_at is None and b"vmcan: guest up" in tail:
                    up_at = time.monotonic() - start
    finally:
        if proc.poll() is None:
            try:
                proc.wait(timeout=0 if timed_out else 10)
            except subprocess.TimeoutExpired:
                pass
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        proc.stdout.close()
    console = b"".join(chunks)
    log.write_bytes(console)
    return console.decode(errors="replace"), timed_out, up_at
