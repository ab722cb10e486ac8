"""The guest's initramfs: a newc cpio archive with busybox, the CAN modules and ``/init``.

Pure functions: :func:`cpio_newc` packs ``(path, mode, data)`` entries into bytes and
:func:`init_script` writes the guest's ``/init``.  The guest loads the modules,
mounts the host root read-only over 9p (virtio) at ``/host``, mounts the run
directory writable at its own host path inside that, chroots into the host root,
creates the vcan interfaces with the host's iproute2 and runs the command script.
"""

from __future__ import annotations

import shlex
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from hil_bench.vmcan.interfaces import CANFD_MTU, parse_interface
from hil_bench.vmcan.visible import HIDDEN_ROOTS, hidden_root

__all__ = [
    "DEFAULT_PARAMS", "Entry", "HOST_TAG", "RUN_TAG", "command_script", "cpio_newc", "init_script",
]

HOST_TAG = "hostroot"
RUN_TAG = "vmcanrun"
#: where the guest keeps each hidden root of the host reachable (``/hidden/tmp`` ...)
HIDDEN_STASH = "/hidden"

# 9p message size: larger than the default 8 KiB makes reading Python packages
# from the host several times faster under TCG.
_MSIZE = 512000

# vcan echoes in its transmit path, as a real controller's driver does on TX done
# (IFF_ECHO), instead of the CAN core looping frames back before the qdisc: with it a
# qdisc on vcan0 (netem delay, tbf) acts on what the other sockets of this host receive.
DEFAULT_PARAMS = {"vcan.ko": "echo=1"}

S_IFDIR = 0o040000
S_IFREG = 0o100000
S_IFLNK = 0o120000


@dataclass(frozen=True)
class Entry:
    """One archive member: ``path`` without leading slash, full ``mode`` (type bits
    included), and ``data`` (file contents or symlink target)."""

    path: str
    mode: int
    data: bytes = b""


def _pad4(n: int) -> bytes:
    return b"\x00" * ((4 - n % 4) % 4)


def cpio_newc(entries: Iterable[Entry]) -> bytes:
    """Pack entries as a SVR4 "newc" cpio archive (the format the kernel unpacks).

    Each member is a 110-byte ASCII header, the NUL-terminated name and the data,
    both padded to 4 bytes, then the ``TRAILER!!!`` member.
    """
    out = bytearray()
    ino = 1
    for entry in [*entries, Entry("TRAILER!!!", 0)]:
        name = entry.path.encode() + b"\x00"
        nlink = 2 if entry.mode & 0o170000 == S_IFDIR else 1
        fields = (
            ino, entry.mode, 0, 0, nlink, 0, len(entry.data), 0, 0, 0, 0, len(name), 0,
        )
        header = b"070701" + b"".join(b"%08X" % f for f in fields)
        out += header + name + _pad4(len(header) + len(name))
        out += entry.data + _pad4(len(entry.data))
        ino += 1
    return bytes(out)


def init_script(
    modules: Sequence[str],
    run_dir: str,
    interfaces: Sequence[str],
    params: Mapping[str, str] | None = None,
    keep_paths: Sequence[str] = (),
) -> str:
    """The guest's ``/init`` (busybox sh).

    Parameters
    ----------
    modules : module file names under ``/modules`` in load order.
    run_dir : absolute host path of the run directory; it is shared writable and
        mounted at the same path inside the chroot, so paths agree on both sides.
    interfaces : vcan interfaces to create and bring up before the command runs
        (``NAME@fd``: with the CAN FD MTU).
    params : module file name -> ``insmod`` parameters (default: vcan with ``echo=1``).
    keep_paths : host directories under a root of ``HIDDEN_ROOTS`` (``/tmp``, ``/run``:
        a checkout, the working directory, a virtual environment) that stay visible,
        read-only, at the same path: the guest mounts a fresh tmpfs on each of those
        roots, which would otherwise hide them (:mod:`hil_bench.vmcan.visible` chooses
        them). Paths under no hidden root are visible anyway and left out.
    """
    q = shlex.quote
    params = DEFAULT_PARAMS if params is None else params
    kept = [p for p in dict.fromkeys(keep_paths) if hidden_root(p) is not None]
    # each hidden root stays reachable under /hidden before its tmpfs covers it
    stash = "\n".join(
        f"mkdir -p {q(HIDDEN_STASH + r)} && mount -o bind {q('/host' + r)} "
        f"{q(HIDDEN_STASH + r)} || echo 'vmcan: stashing {r} failed'"
        for r in HIDDEN_ROOTS
    )
    covers = "\n".join(f"mount -t tmpfs {q(r.strip('/').replace('/', '_'))} {q('/host' + r)}"
                       for r in HIDDEN_ROOTS)
    keep = "\n".join(
        f"mkdir -p {q('/host' + p)} && mount -o bind {q(HIDDEN_STASH + p)} "
        f"{q('/host' + p)} || echo 'vmcan: keeping {p} failed'"
        for p in kept
    )
    insmods = "\n".join(
        f"insmod /modules/{q(m)} {params.get(m, '')} || echo 'vmcan: insmod {m} failed'"
        for m in modules
    )
    specs = [parse_interface(i) for i in interfaces]
    links = " ; ".join(
        f"ip link add dev {q(v.name)} type vcan && "
        + (f"ip link set dev {q(v.name)} mtu {CANFD_MTU} && " if v.fd else "")
        + f"ip link set dev {q(v.name)} up" for v in specs
    )
    ctl = f"{run_dir}/.vmcan"
    opts = f"trans=virtio,version=9p2000.L,msize={_MSIZE}"
    return f"""#!/bin/busybox sh
/bin/busybox mkdir -p /proc /sys /dev /host /usr/bin /sbin /usr/sbin
/bin/busybox --install -s
export PATH=/bin:/sbin:/usr/bin:/usr/sbin
mount -t proc proc /proc
mount -t sysfs sys /sys
mount -t devtmpfs dev /dev
{insmods}
mount -t 9p -o {opts},ro,cache=loose {HOST_TAG} /host || echo 'vmcan: host root mount failed'
mount -t proc proc /host/proc
mount -t sysfs sys /host/sys
mount -t devtmpfs dev /host/dev
mkdir -p /host/dev/shm /host/dev/pts
mount -t tmpfs shm /host/dev/shm
mount -t devpts pts /host/dev/pts
{stash}
{covers}
{keep}
# After the tmpfs mounts: a run directory under /tmp needs its mount point in the tmpfs.
mkdir -p {q('/host' + run_dir)}
mount -t 9p -o {opts} {RUN_TAG} {q('/host' + run_dir)} || echo 'vmcan: run dir mount failed'
echo 'vmcan: guest up'
chroot /host /usr/bin/env -i PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \\
    /bin/sh -c {q(f"ip link set dev lo up ; {links}" if links else "ip link set dev lo up")} \\
    > {q('/host' + ctl + '/setup.txt')} 2>&1
chroot /host /bin/sh {q(ctl + "/cmd.sh")} > {q('/host' + ctl + '/output.txt')} 2>&1
echo $? > {q('/host' + ctl + '/rc')}
sync
umount {q('/host' + run_dir)}
echo 'vmcan: guest done'
poweroff -f
"""


def command_script(
    argv: Sequence[str],
    cwd: str,
    env: dict[str, str],
) -> str:
    """The command as a POSIX sh script run inside the chroot with a clean environment."""
    q = shlex.quote
    assignments = " ".join(f"{q(k + '=' + v)}" for k, v in sorted(env.items()))
    return (
        "#!/bin/sh\n"
        f"cd {q(cwd)} || exit 125\n"
        f"exec /usr/bin/env -i {assignments} {' '.join(q(a) for a in argv)}\n"
    )
