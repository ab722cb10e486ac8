"""Native vcan: when this kernel has CAN, run the command here instead of in a guest."""

from __future__ import annotations

import os
import socket
import subprocess
import time
from collections.abc import Sequence
from pathlib import Path

from hil_bench.vmcan.interfaces import CANFD_MTU, parse_interface
from hil_bench.vmcan.result import VcanRun, VmError

__all__ = ["native_vcan_available", "run_native"]

_SBIN_PATH = "/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin"


def _ip(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        ["ip", *args], capture_output=True, text=True, check=False,
        env={**os.environ, "PATH": _SBIN_PATH},
    )


def _exists(name: str) -> bool:
    return _ip("link", "show", "dev", name).returncode == 0


def native_vcan_available() -> bool:
    """True when AF_CAN works here and vcan0 exists or ``ip link add ... type vcan`` works."""
    try:
        socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()
    except (OSError, AttributeError):
        return False
    if _exists("vcan0"):
        return True
    if _ip("link", "add", "dev", "vcan0", "type", "vcan").returncode != 0:
        return False
    _ip("link", "delete", "dev", "vcan0")
    return True


def run_native(
    argv: Sequence[str],
    run_dir: Path,
    *,
    interfaces: Sequence[str] = ("vcan0",),
    env: dict[str, str] | None = None,
    cwd: str | None = None,
    timeout_s: float = 540.0,
) -> VcanRun:
    """Run ``argv`` on this kernel with ``interfaces`` up; interfaces it had to create it
    deletes afterwards, existing ones (a laptop's own vcan0) are left as found."""
    run_dir = run_dir.resolve()
    (run_dir / "out").mkdir(parents=True, exist_ok=True)
    created: list[str] = []
    setup: list[str] = []
    try:
        for name, fd in map(parse_interface, interfaces):
            if not _exists(name):
                res = _ip("link", "add", "dev", name, "type", "vcan")
                if res.returncode != 0:
                    raise VmError(f"cannot create {name}: {res.stderr.strip()}")
                created.append(name)
            if fd:   # the MTU changes only while the interface is down
                _ip("link", "set", "dev", name, "down")
                res = _ip("link", "set", "dev", name, "mtu", str(CANFD_MTU))
                if res.returncode != 0:
                    raise VmError(f"cannot give {name} the CAN FD MTU: {res.stderr.strip()}")
            res = _ip("link", "set", "dev", name, "up")
            setup.append(res.stdout + res.stderr)
        start = time.monotonic()
        try:
            done = subprocess.run(
                list(argv), cwd=cwd, env=env, stdin=subprocess.DEVNULL,
                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                timeout=timeout_s, check=False,
            )
        except subprocess.TimeoutExpired as exc:
            raise VmError(f"command timed out after {timeout_s:.0f} s") from exc
        wall = time.monotonic() - start
    finally:
        for name in created:
            _ip("link", "delete", "dev", name)
    return VcanRun(
        returncode=done.returncode, output=done.stdout, out_dir=run_dir / "out",
        backend="native", wall_s=wall, setup="".join(setup),
    )
