"""Build, cache and enter a Debian arm64 root run by qemu-user (binfmt_misc).

Steps (each skipped when its result is cached, under a file lock, so concurrent callers
wait instead of building twice):

1. ``qemu-user-static`` and ``debootstrap`` from apt when missing (root required; set
   ``SPHERE_HIL_ARM64_INSTALL=0`` to make that an error);
2. ``binfmt_misc`` mounted and the ``qemu-aarch64`` format registered from
   ``/usr/lib/binfmt.d/qemu-aarch64.conf``;
3. ``debootstrap --arch=arm64 --variant=minbase`` of Debian bookworm with python3, venv
   and pip into ``CACHE/root`` (built beside it and renamed when complete);
4. the project's dependencies as aarch64 wheels at the versions installed on the host
   (``pip download`` on the host: pip cannot reach an index from inside the root), then
   ``pip install --no-index`` into a venv ``/opt/venv`` of the root. Pure-Python packages
   published only as source (filterpy) are built into a wheel on the host first.

The checkout is not installed: :func:`run_in_root` bind-mounts it read-only at
``/src`` and puts it first on ``PYTHONPATH``, so the root always runs the code of this
checkout. ``CACHE`` is ``$SPHERE_HIL_ARM64_CACHE`` or ``~/.cache/sphere-hil/arm64``
(about 700 MB).
"""

from __future__ import annotations

import fcntl
import os
import re
import shlex
import shutil
import subprocess
import sys
import tomllib
from collections.abc import Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

__all__ = ["Arm64Error", "Arm64Root", "cache_root", "ensure_root", "run_in_root",
           "host_requirements", "CHECKOUT"]

#: the checkout this package runs from (mounted at /src in the root)
CHECKOUT = Path(__file__).resolve().parents[2]
SUITE = "bookworm"
MIRROR = "http://deb.debian.org/debian"
BINFMT = Path("/proc/sys/fs/binfmt_misc")
#: dependencies needed to run the controller and the bench (no dev tools)
_PYTHON = "3.11"
_PLATFORMS = ("manylinux2014_aarch64", "manylinux_2_17_aarch64", "manylinux_2_28_aarch64")


class Arm64Error(RuntimeError):
    """The arm64 root could not be had; the message says what is missing."""


@dataclass(frozen=True)
class Arm64Root:
    """A complete root: its directory and the Python to run inside it."""

    path: Path
    python: str = "/opt/venv/bin/python"


def cache_root() -> Path:
    """``$SPHERE_HIL_ARM64_CACHE`` or ``~/.cache/sphere-hil/arm64``."""
    env = os.environ.get("SPHERE_HIL_ARM64_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "sphere-hil" / "arm64"


def _run(argv: Sequence[str], what: str, **kw) -> str:
    try:
        done = subprocess.run(list(argv), capture_output=True, text=True, check=False, **kw)
    except OSError as exc:
        raise Arm64Error(f"{what}: {exc}") from exc
    if done.returncode != 0:
        tail = (done.stdout + done.stderr).strip().splitlines()[-15:]
        raise Arm64Error(f"{what} failed ({done.returncode}):\n" + "\n".join(tail))
    return done.stdout


@contextmanager
def _locked(name: str):
    path = cache_root() / name
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield


def _ensure_tools() -> None:
    missing = [pkg for tool, pkg in (("qemu-aarch64-static", "qemu-user-static"),
                                     ("debootstrap", "debootstrap")) if not shutil.which(tool)]
    if not missing:
        return
    if os.environ.get("SPHERE_HIL_ARM64_INSTALL", "1") == "0" or os.geteuid() != 0:
        raise Arm64Error(f"missing {' '.join(missing)}: run as root: apt-get install "
                         f"{' '.join(missing)}")
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    try:
        _run(["apt-get", "install", "-y", "--no-install-recommends", *missing],
             "apt-get install", env=env)
    except Arm64Error:
        _run(["apt-get", "update", "-q"], "apt-get update", env=env)
        _run(["apt-get", "install", "-y", "--no-install-recommends", *missing],
             "apt-get install", env=env)


def _ensure_binfmt() -> None:
    if (BINFMT / "qemu-aarch64").exists():
        return
    if not (BINFMT / "register").exists():
        _run(["mount", "-t", "binfmt_misc", "binfmt_misc", str(BINFMT)], "mounting binfmt_misc")
    conf = Path("/usr/lib/binfmt.d/qemu-aarch64.conf")
    if not conf.exists():
        raise Arm64Error(f"{conf} missing: apt-get install qemu-user-static")
    line = next(x for x in conf.read_text().splitlines() if x.startswith(":"))
    try:
        (BINFMT / "register").write_text(line + "\n")
    except OSError as exc:
        raise Arm64Error(f"registering qemu-aarch64 with binfmt_misc: {exc}") from exc


def host_requirements() -> list[str]:
    """``name==version`` of every runtime dependency in pyproject.toml, at the version
    installed on the host, so the root differs from the host in the CPU only."""
    deps = tomllib.loads((CHECKOUT / "pyproject.toml").read_text())["project"]["dependencies"]
    out = []
    for spec in deps:
        name = re.match(r"[A-Za-z0-9_.-]+", spec).group(0)
        out.append(f"{name}=={metadata.version(name)}")
    return out


def _debootstrap(root: Path) -> None:
    """debootstrap into ``root.partial`` and rename it to ``root`` when complete. An
    earlier attempt cut short (a timeout: the second stage runs emulated, 3 min on an
    idle machine, half an hour on a loaded one) is resumed: its packages are unpacked,
    so ``dpkg --configure -a`` finishes it."""
    partial = root.with_name(root.name + ".partial")
    if (partial / "usr" / "bin" / "python3").exists() and (partial / "var/lib/dpkg").is_dir():
        _run(["chroot", str(partial), "/usr/bin/dpkg", "--configure", "-a"],
             "resuming the cut-short debootstrap (dpkg --configure -a)",
             env={"PATH": "/usr/sbin:/usr/bin:/sbin:/bin", "DEBIAN_FRONTEND": "noninteractive"})
    else:
        _run(["debootstrap", "--arch=arm64", "--variant=minbase",
              "--include=python3,python3-venv,python3-pip", SUITE, str(partial), MIRROR],
             "debootstrap (about 3 min)")
    partial.rename(root)


def _install_wheels(root: Path) -> None:
    wheels = root / "opt" / "wheels"
    shutil.rmtree(wheels, ignore_errors=True)
    wheels.mkdir(parents=True)
    reqs = host_requirements()
    pip_target = ["--only-binary=:all:", "--python-version", _PYTHON, "--implementation",
                  "cp", *[a for p in _PLATFORMS for a in ("--platform", p)], "-d", str(wheels)]
    binary = []
    for req in reqs:
        probe = subprocess.run([sys.executable, "-m", "pip", "download", "--no-deps",
                                *pip_target, req], capture_output=True, text=True, check=False)
        if probe.returncode == 0:
            binary.append(req)
        else:  # published as source only (filterpy, pure Python): its wheel is built here
            _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-w", str(wheels), req],
                 f"building a wheel of {req}")
    # with their dependencies; those of the source-only ones are among ``reqs``
    _run([sys.executable, "-m", "pip", "download", *pip_target, *binary],
         "pip download of the aarch64 wheels")
    with _mounted(root):
        _chroot(root, ["/usr/bin/python3", "-m", "venv", "/opt/venv"], {}, "creating /opt/venv")
        _chroot(root, ["/opt/venv/bin/pip", "install", "--no-index", "--find-links",
                       "/opt/wheels", *reqs], {}, "pip install in the root (about 2 min)")
    (root / ".complete").write_text("\n".join(reqs) + "\n")


def ensure_root() -> Arm64Root:
    """The cached arm64 root, built (steps of the module docstring) when missing or
    when the host's dependency versions changed."""
    with _locked("root.lock"):
        _ensure_tools()
        _ensure_binfmt()
        root = cache_root() / "root"
        if not (root / "usr" / "bin" / "python3").exists():
            shutil.rmtree(root, ignore_errors=True)
            _debootstrap(root)
        done = root / ".complete"
        if not done.exists() or done.read_text().split() != host_requirements():
            _install_wheels(root)
    return Arm64Root(root)


@contextmanager
def _mounted(root: Path, binds: Mapping[str, tuple[Path, bool]] | None = None):
    """/proc (numba reads /proc/cpuinfo) and ``binds`` (inside path -> (host path,
    writable)) mounted in the root for the duration."""
    # a caller killed before its ``finally`` leaves its mounts: take them down first
    stale = [line.split()[1] for line in Path("/proc/mounts").read_text().splitlines()
             if line.split()[1].startswith(str(root) + "/")]
    for target in sorted(stale, reverse=True):
        subprocess.run(["umount", "-l", target], check=False, capture_output=True)
    mounts = []
    try:
        _run(["mount", "-t", "proc", "proc", str(root / "proc")], "mounting /proc")
        mounts.append(root / "proc")
        for inside, (host, writable) in (binds or {}).items():
            target = root / inside.lstrip("/")
            target.mkdir(parents=True, exist_ok=True)
            _run(["mount", "--bind", str(host), str(target)], f"binding {host}")
            mounts.append(target)
            if not writable:
                _run(["mount", "-o", "remount,bind,ro", str(target)], f"read-only {target}")
        yield
    finally:
        for target in reversed(mounts):
            subprocess.run(["umount", "-l", str(target)], check=False, capture_output=True)


def _chroot(root: Path, argv: Sequence[str], env: Mapping[str, str], what: str,
            timeout_s: float | None = None) -> subprocess.CompletedProcess:
    base = {"PATH": "/opt/venv/bin:/usr/local/bin:/usr/bin:/bin:/usr/sbin:/sbin",
            "HOME": "/root", "LANG": "C.UTF-8"}
    cmd = ["env", "-i", *[f"{k}={v}" for k, v in {**base, **env}.items()],
           "chroot", str(root), *argv]
    done = subprocess.run(cmd, capture_output=True, text=True, check=False, timeout=timeout_s)
    if what and done.returncode != 0:
        tail = (done.stdout + done.stderr).strip().splitlines()[-15:]
        raise Arm64Error(f"{what} failed ({done.returncode}):\n" + "\n".join(tail))
    return done


def run_in_root(argv: Sequence[str], out_dir: Path, env: Mapping[str, str] | None = None,
                timeout_s: float = 3600.0) -> subprocess.CompletedProcess:
    """Run ``argv`` in the arm64 root with this checkout at ``/src`` (read-only, first on
    ``PYTHONPATH``, the working directory) and ``out_dir`` at ``/out`` (writable).

    numba's cache lives in the root (``/opt/numba-cache``), so kernels compiled under
    emulation once are loaded on later runs. Returns the completed process (not raised
    on a non-zero status: the caller reads the verdict).
    """
    root = ensure_root()
    out_dir.mkdir(parents=True, exist_ok=True)
    inner = {"PYTHONPATH": "/src", "NUMBA_CACHE_DIR": "/opt/numba-cache",
             "MPLCONFIGDIR": "/opt/mpl", "PYTHONDONTWRITEBYTECODE": "1", **(env or {})}
    script = f"cd /src && exec {' '.join(shlex.quote(a) for a in argv)}"
    with _locked("run.lock"), _mounted(root.path, {"/src": (CHECKOUT, False),
                                                   "/out": (out_dir.resolve(), True)}):
        return _chroot(root.path, ["/bin/sh", "-c", script], inner, "", timeout_s)

