"""What the guest needs, from Debian's own packages: located, installed, cached, checked.

* ``qemu-system-x86_64`` (package ``qemu-system-x86``) and a static ``busybox``
  (``busybox-static``) are installed with ``apt-get`` when missing;
* the guest kernel is a Debian ``linux-image-<abi>-amd64`` package fetched with
  ``apt-get download`` and unpacked with ``dpkg-deb -x`` into the cache
  (``$SPHERE_HIL_VM_CACHE``, default ``~/.cache/sphere-hil/vm``); its modules
  supply vcan, can, can-raw, can-bcm, 9p and the qdiscs;
* the guest chroots into the host root, so ``ip``/``tc`` (``iproute2``) and
  ``candump`` (``can-utils``) must exist on the host.

Several test sessions on one machine share the cache: fetching and checking hold a file
lock (``assets.lock`` in the cache), and a kernel is unpacked beside its final place and
renamed into it, so no caller ever sees a half-unpacked kernel or deletes another's.

Set ``SPHERE_HIL_VM_INSTALL=0`` to forbid installing (then a missing piece is an
error naming the package) and ``SPHERE_HIL_VM_KERNEL_PKG`` to pin the kernel package.
"""

from __future__ import annotations

import fcntl
import os
import shutil
import struct
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

from hil_bench.vmcan.kmod import ModuleError, find_modules, load_order, module_depends

__all__ = ["AssetsError", "GuestAssets", "ensure_assets", "cache_dir", "GUEST_MODULES"]

# Modules the guest loads (their dependencies are resolved from .modinfo).
GUEST_MODULES = (
    "virtio_pci", "9pnet_virtio", "9p",
    "can", "can_raw", "can_bcm", "can_dev", "vcan",
    "sch_tbf", "sch_netem", "sch_prio", "cls_basic", "em_canid",
)

_HOST_TOOLS = {  # command -> Debian package that provides it
    "ip": "iproute2",
    "tc": "iproute2",
    "candump": "can-utils",
    "cansend": "can-utils",
}


class AssetsError(RuntimeError):
    """Something the guest needs is missing and could not be installed."""


@dataclass(frozen=True)
class GuestAssets:
    """Checked paths of everything a guest boot needs."""

    qemu: Path
    busybox: Path
    kernel: Path                       # vmlinuz
    kernel_release: str                # e.g. 6.1.0-58-amd64
    modules: tuple[Path, ...]          # .ko files in load order


def cache_dir() -> Path:
    """The cache directory (``$SPHERE_HIL_VM_CACHE`` or ``~/.cache/sphere-hil/vm``)."""
    env = os.environ.get("SPHERE_HIL_VM_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "sphere-hil" / "vm"


def _may_install() -> bool:
    return os.environ.get("SPHERE_HIL_VM_INSTALL", "1") != "0"


def _run(argv: list[str], what: str) -> str:
    try:
        done = subprocess.run(argv, capture_output=True, text=True, timeout=900, check=False)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise AssetsError(f"{what}: {' '.join(argv)}: {exc}") from exc
    if done.returncode != 0:
        tail = (done.stderr or done.stdout).strip().splitlines()[-5:]
        raise AssetsError(
            f"{what}: `{' '.join(argv)}` exited {done.returncode}: {' | '.join(tail)}"
        )
    return done.stdout


def _apt_install(packages: list[str]) -> None:
    if not _may_install():
        raise AssetsError(
            f"missing Debian package(s) {', '.join(packages)} and SPHERE_HIL_VM_INSTALL=0; "
            f"install with: apt-get install --no-install-recommends {' '.join(packages)}"
        )
    if os.geteuid() != 0 or shutil.which("apt-get") is None:
        raise AssetsError(
            f"missing {', '.join(packages)}; run as root: "
            f"apt-get install --no-install-recommends {' '.join(packages)}"
        )
    env_argv = ["env", "DEBIAN_FRONTEND=noninteractive", "apt-get", "install", "-y", "-q",
                "--no-install-recommends", *packages]
    try:
        _run(env_argv, "installing guest packages")
    except AssetsError:
        # A fresh machine has no package lists yet.
        _run(["apt-get", "update", "-q"], "apt-get update")
        _run(env_argv, "installing guest packages")


def is_static_elf(path: Path) -> bool:
    """True for an ELF executable without a program interpreter (``PT_INTERP``)."""
    data = path.read_bytes()[:65536]
    if data[:4] != b"\x7fELF" or data[4] != 2:
        return False
    phoff = struct.unpack_from("<Q", data, 0x20)[0]
    phentsize, phnum = struct.unpack_from("<HH", data, 0x36)
    for i in range(phnum):
        if struct.unpack_from("<I", data, phoff + i * phentsize)[0] == 3:
            return False
    return True


def _ensure_host_programs() -> tuple[Path, Path]:
    missing: list[str] = []
    qemu = shutil.which("qemu-system-x86_64")
    if qemu is None:
        missing.append("qemu-system-x86")
    busybox = Path("/bin/busybox")
    if not (busybox.exists() and is_static_elf(busybox)):
        missing.append("busybox-static")
    for tool, package in _HOST_TOOLS.items():
        if shutil.which(tool, path="/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin") \
                is None and package not in missing:
            missing.append(package)
    if missing:
        _apt_install(missing)
        qemu = shutil.which("qemu-system-x86_64")
    if qemu is None or not (busybox.exists() and is_static_elf(busybox)):
        raise AssetsError("qemu-system-x86_64 or a static /bin/busybox still missing after install")
    return Path(qemu), busybox


def _kernel_package() -> str:
    pinned = os.environ.get("SPHERE_HIL_VM_KERNEL_PKG")
    if pinned:
        return pinned
    cached = sorted((cache_dir() / "kernel").glob("linux-image-*/.complete"))
    if cached:
        return cached[-1].parent.name
    out = _run(["apt-cache", "depends", "linux-image-amd64"], "resolving the kernel package")
    if "linux-image-" not in out.split("\n", 1)[-1]:
        _run(["apt-get", "update", "-q"], "apt-get update")
        out = _run(["apt-cache", "depends", "linux-image-amd64"], "resolving the kernel package")
    for line in out.splitlines():
        word = line.split(":", 1)[-1].strip()
        if line.strip().startswith("Depends:") and word.startswith("linux-image-"):
            return word
    raise AssetsError("cannot resolve linux-image-amd64 to a kernel package: " + out.strip())


def _ensure_kernel(package: str) -> Path:
    root = cache_dir() / "kernel" / package
    if (root / ".complete").exists():
        return root
    if not _may_install():
        raise AssetsError(f"guest kernel {package} not in {root} and SPHERE_HIL_VM_INSTALL=0")
    root.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=root.parent, prefix=".fetch-") as work:
        download, unpacked = Path(work) / "download", Path(work) / "root"
        download.mkdir()
        _run(["sh", "-c", f"cd '{download}' && apt-get download '{package}'"],
             f"downloading {package}")
        debs = sorted(download.glob("*.deb"))
        if not debs:
            raise AssetsError(f"apt-get download {package} produced no .deb")
        _run(["dpkg-deb", "-x", str(debs[0]), str(unpacked)], f"unpacking {package}")
        (unpacked / ".complete").write_text(debs[0].name + "\n")
        shutil.rmtree(root, ignore_errors=True)  # an incomplete earlier attempt
        unpacked.rename(root)
    return root


def ensure_assets() -> GuestAssets:
    """Locate (installing and caching what is missing) and check the guest's pieces.

    Raises
    ------
    AssetsError
        naming the missing piece and the Debian package that provides it.
    """
    lock_path = cache_dir() / "assets.lock"
    lock_path.parent.mkdir(parents=True, exist_ok=True)
    with open(lock_path, "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # one fetch at a time per cache (module docstring)
        qemu, busybox = _ensure_host_programs()
        package = _kernel_package()
        root = _ensure_kernel(package)
    kernels = sorted((root / "boot").glob("vmlinuz-*"))
    if not kernels:
        raise AssetsError(f"{package} has no /boot/vmlinuz-*; delete {root} to refetch")
    release = kernels[-1].name.removeprefix("vmlinuz-")
    tree = root / "lib" / "modules" / release
    index = find_modules(tree)
    depends: dict[str, tuple[str, ...]] = {}
    try:
        pending = list(GUEST_MODULES)
        while pending:
            name = pending.pop().replace("-", "_")
            if name in depends:
                continue
            if name not in index:
                raise ModuleError(f"module {name!r} not in {package}")
            depends[name] = module_depends(index[name].read_bytes())
            pending.extend(depends[name])
        order = load_order(GUEST_MODULES, depends)
    except ModuleError as exc:
        raise AssetsError(f"guest kernel {package}: {exc}") from exc
    return GuestAssets(
        qemu=qemu,
        busybox=busybox,
        kernel=kernels[-1],
        kernel_release=release,
        modules=tuple(index[m] for m in order),
    )
