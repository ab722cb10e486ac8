"""One entry point: run a command on a kernel with vcan, natively or in the QEMU guest.

``SPHERE_HIL_VCAN`` chooses the backend: ``auto`` (default: native when this kernel
can create vcan, else the guest), ``native`` or ``qemu``.
"""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path

from hil_bench.vmcan.guest import run_in_guest
from hil_bench.vmcan.native import native_vcan_available, run_native
from hil_bench.vmcan.result import VcanRun, VmError

__all__ = ["run_with_vcan", "choose_backend", "guest_env"]

_STD_PATH = "/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin"


def choose_backend(requested: str | None = None) -> str:
    """``"native"`` or ``"qemu"`` from ``requested`` / ``$SPHERE_HIL_VCAN`` / probing."""
    choice = (requested or os.environ.get("SPHERE_HIL_VCAN") or "auto").lower()
    if choice not in ("auto", "native", "qemu"):
        raise VmError(f"SPHERE_HIL_VCAN must be auto, native or qemu, not {choice!r}")
    if choice == "auto":
        return "native" if native_vcan_available() else "qemu"
    if choice == "native" and not native_vcan_available():
        raise VmError("native vcan requested but this kernel cannot create a vcan interface")
    return choice


def guest_env(out_dir: Path, extra: Mapping[str, str] | None = None) -> dict[str, str]:
    """The command's environment: this Python's bin directory first on PATH (so the
    project's console scripts resolve), no bytecode writes (the guest's root is
    read-only), ``VMCAN_OUT`` for files to hand back."""
    env = {
        "PATH": f"{Path(sys.executable).parent}:{_STD_PATH}",
        "HOME": "/tmp",
        "LANG": "C.UTF-8",
        "PYTHONDONTWRITEBYTECODE": "1",
        "PYTHONUNBUFFERED": "1",
        "VMCAN_OUT": str(out_dir),
    }
    for key in ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE"):
        if key in os.environ:
            env[key] = os.environ[key]
    env.update(extra or {})
    return env


def run_with_vcan(
    argv: Sequence[str],
    *,
    interfaces: Sequence[str] = ("vcan0",),
    run_dir: Path | None = None,
    env: Mapping[str, str] | None = None,
    cwd: str | None = None,
    backend: str | None = None,
    timeout_s: float = 540.0,
) -> VcanRun:
    """Run ``argv`` where ``interfaces`` (vcan) are up; return its status, output and files.

    Parameters
    ----------
    argv : the command, e.g. ``[sys.executable, "-m", "pytest", ...]``.
    interfaces : vcan interfaces to bring up (``("vcan0", "vcan1")`` for two;
        ``"vcan3@fd"`` with the CAN FD MTU).
    run_dir : where the run's files go (``run_dir/out`` is ``$VMCAN_OUT``); a new
        temporary directory when omitted (left in place for inspection).
    env : extra environment variables for the command.
    backend : ``"auto"``, ``"native"`` or ``"qemu"`` (default ``$SPHERE_HIL_VCAN``).

    Raises
    ------
    VmError, AssetsError
        no vcan could be had; the message says what is missing.
    """
    run_dir = Path(run_dir or tempfile.mkdtemp(prefix="vmcan-")).resolve()
    full_env = guest_env(run_dir / "out", env)
    if choose_backend(backend) == "native":
        native_env = {**os.environ, **full_env}
        return run_native(argv, run_dir, interfaces=interfaces, env=native_env, cwd=cwd,
                          timeout_s=timeout_s)
    return run_in_guest(argv, run_dir, interfaces=interfaces, env=full_env, cwd=cwd,
                        timeout_s=timeout_s)
