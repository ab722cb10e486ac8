"""The pure parts of the vcan harness: cpio packing, module order, guest scripts, QEMU line.

These need no guest (no ``vm`` marker): they run in every test session.
"""

from __future__ import annotations

import shutil
import struct
import subprocess
import sys
from pathlib import Path

import can
import pytest

from hil_bench.vmcan.assets import GuestAssets, is_static_elf
from hil_bench.vmcan.compare import first_difference, frame_words
from hil_bench.vmcan.guest import qemu_argv
from hil_bench.vmcan.initramfs import (
    S_IFDIR,
    S_IFLNK,
    S_IFREG,
    Entry,
    command_script,
    cpio_newc,
    init_script,
)
from hil_bench.vmcan.kmod import ModuleError, load_order, modinfo, module_depends
from hil_bench.vmcan.result import VcanRun, VmError
from hil_bench.vmcan.runner import choose_backend
from hil_bench.vmcan.visible import hidden_root, interpreter_paths, paths_to_keep


def _elf_with_modinfo(payload: bytes) -> bytes:
    """A minimal ELF64 (little endian) holding a ``.modinfo`` section."""
    shstr = b"\x00.shstrtab\x00.modinfo\x00"
    data_off = 64
    shstr_off = data_off + len(payload)
    shoff = shstr_off + len(shstr)
    shoff += (8 - shoff % 8) % 8
    header = bytearray(64)
    header[:6] = b"\x7fELF\x02\x01"
    struct.pack_into("<Q", header, 0x28, shoff)
    struct.pack_into("<HHH", header, 0x3A, 64, 3, 1)

    def sh(name: int, offset: int, size: int) -> bytes:
        out = bytearray(64)
        struct.pack_into("<I", out, 0, name)
        struct.pack_into("<QQ", out, 0x18, offset, size)
        return bytes(out)

    body = bytes(header) + payload + shstr
    body += b"\x00" * (shoff - len(body))
    return body + sh(0, 0, 0) + sh(1, shstr_off, len(shstr)) + sh(11, data_off, len(payload))


def test_modinfo_reads_depends_from_the_elf_section() -> None:
    elf = _elf_with_modinfo(b"license=GPL\x00depends=can-dev,can\x00name=vcan\x00")
    assert modinfo(elf)["name"] == "vcan"
    assert module_depends(elf) == ("can_dev", "can")
    assert module_depends(_elf_with_modinfo(b"depends=\x00")) == ()


def test_modinfo_rejects_a_non_elf_file() -> None:
    with pytest.raises(ModuleError):
        modinfo(b"not an elf at all" * 8)


def test_load_order_puts_dependencies_first_once() -> None:
    deps = {"9p": ("9pnet", "netfs"), "9pnet_virtio": ("9pnet", "virtio"), "9pnet": (),
            "netfs": (), "virtio": (), "vcan": ("can_dev",), "can_dev": ()}
    order = load_order(["9pnet_virtio", "9p", "vcan"], deps)
    assert sorted(order) == sorted(deps)
    for name, needs in deps.items():
        assert all(order.index(d) < order.index(name) for d in needs)


def test_load_order_names_missing_modules_and_cycles() -> None:
    with pytest.raises(ModuleError, match="'vcan' not in"):
        load_order(["vcan"], {})
    with pytest.raises(ModuleError, match="cycle: a -> b -> a"):
        load_order(["a"], {"a": ("b",), "b": ("a",)})


@pytest.mark.skipif(shutil.which("busybox") is None, reason="busybox not installed")
def test_cpio_newc_unpacks_with_busybox_cpio(tmp_path: Path) -> None:
    archive = cpio_newc([
        Entry("bin", S_IFDIR | 0o755),
        Entry("bin/tool", S_IFREG | 0o755, b"#!/bin/sh\necho odd-length\n"),
        Entry("bin/alias", S_IFLNK | 0o777, b"tool"),
        Entry("data.bin", S_IFREG | 0o644, bytes(range(7))),
    ])
    assert len(archive) % 4 == 0
    subprocess.run(["busybox", "cpio", "-i", "-d"], input=archive, cwd=tmp_path,
                   check=True, capture_output=True)
    assert (tmp_path / "bin" / "tool").read_text() == "#!/bin/sh\necho odd-length\n"
    assert (tmp_path / "bin" / "tool").stat().st_mode & 0o777 == 0o755
    assert (tmp_path / "bin" / "alias").readlink() == Path("tool")
    assert (tmp_path / "data.bin").read_bytes() == bytes(range(7))


def test_init_script_loads_in_order_and_mounts_the_run_dir_after_tmp() -> None:
    text = init_script(["can.ko", "vcan.ko"], "/tmp/run dir", ["vcan0", "vcan1"])
    assert text.index("insmod /modules/can.ko") < text.index("insmod /modules/vcan.ko echo=1")
    # a run directory under /tmp must be mounted after the guest's tmpfs covers /tmp
    assert text.index("mount -t tmpfs tmp /host/tmp") < text.index("vmcanrun '/host/tmp/run dir'")
    assert "ip link add dev vcan0 type vcan" in text and "dev vcan1 up" in text
    assert "ro,cache=loose hostroot /host" in text


def test_init_script_binds_kept_paths_back_after_the_tmpfs_covers_them() -> None:
    text = init_script(["vcan.ko"], "/tmp/run", ["vcan0"],
                       keep_paths=["/tmp/venv x", "/run/user/1/env", "/opt/py"])
    for root in ("tmp", "run"):
        stash = text.index(f"mount -o bind /host/{root} /hidden/{root}")
        cover = text.index(f"mount -t tmpfs {root} /host/{root}")
        assert stash < cover
    assert text.index("mount -t tmpfs tmp /host/tmp") < text.index(
        "mount -o bind '/hidden/tmp/venv x' '/host/tmp/venv x'")
    assert "mount -o bind /hidden/run/user/1/env /host/run/user/1/env" in text
    assert "/opt/py" not in text  # not hidden: visible through the host root as it is


def test_paths_to_keep_resolves_links_drops_nested_and_unhidden(tmp_path: Path) -> None:
    base = tmp_path.resolve()
    if hidden_root(str(base)) is None:
        pytest.skip(f"the test's temporary directory {base} is not under /tmp or /run")
    (base / "venv" / "lib").mkdir(parents=True)
    (base / "real").mkdir()
    (base / "link").symlink_to(base / "real")
    kept = paths_to_keep([str(base / "venv" / "lib"), str(base / "venv"),
                          str(base / "link"), str(base / "missing"), "/usr", "relative",
                          str(base / "venv" / "lib" / ".." / "lib")])
    assert kept == sorted([str(base / "venv"), str(base / "link"), str(base / "real")])
    assert hidden_root("/tmp") is None and hidden_root("/tmpx/a") is None
    assert hidden_root("/run/a") == "/run"


def test_interpreter_paths_cover_the_executable_prefixes_and_sys_path(monkeypatch,
                                                                     tmp_path: Path) -> None:
    exe = tmp_path / "venv" / "bin" / "python"
    monkeypatch.setattr(sys, "executable", str(exe))
    monkeypatch.setattr(sys, "prefix", str(tmp_path / "venv"))
    monkeypatch.setattr(sys, "path", ["", str(tmp_path / "lib.zip"), str(tmp_path),
                                      "__editable__.x.finder.__path_hook__"])
    paths = interpreter_paths()
    assert str(exe.parent) in paths and str(tmp_path / "venv") in paths
    assert sys.base_prefix in paths
    assert str(tmp_path) in paths  # the zip archive's directory and the plain entry
    assert "" not in paths and not any("__path_hook__" in p for p in paths)


def test_command_script_quotes_arguments_and_clears_the_environment() -> None:
    text = command_script(["python3", "-c", "print('a b')"], "/w d", {"X": "1 2"})
    assert "cd '/w d'" in text
    assert "exec /usr/bin/env -i 'X=1 2' python3 -c 'print('\"'\"'a b'\"'\"')'" in text


def test_qemu_line_has_no_network_device_and_a_read_only_host_root(tmp_path: Path) -> None:
    assets = GuestAssets(Path("/q"), Path("/bb"), Path("/vmlinuz"), "6.1", ())
    argv = qemu_argv(assets, tmp_path / "i", tmp_path)
    assert "-nodefaults" in argv and argv[argv.index("-nic") + 1] == "none"
    assert not any(a.startswith(("-netdev", "-net")) and a != "-nic" for a in argv)
    assert not any(a.startswith(("user", "tap", "bridge")) for a in argv[1:])
    shares = [argv[i + 1] for i, a in enumerate(argv) if a == "-virtfs"]
    assert "path=/," in shares[0] and "readonly=on" in shares[0]
    assert f"path={tmp_path}," in shares[1] and "readonly" not in shares[1]
    assert argv[argv.index("-machine") + 1] == "pc,accel=tcg"


def test_static_elf_check(tmp_path: Path) -> None:
    assert not is_static_elf(Path("/bin/sh").resolve())  # dynamically linked
    (tmp_path / "x").write_bytes(b"#!/bin/sh\n")
    assert not is_static_elf(tmp_path / "x")


def test_backend_choice_rejects_unknown_names() -> None:
    with pytest.raises(VmError, match="auto, native or qemu"):
        choose_backend("kvm")


def test_run_result_lists_its_files(tmp_path: Path) -> None:
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "a.json").write_text("{}")
    run = VcanRun(returncode=0, output="", out_dir=tmp_path, backend="qemu", wall_s=1.0)
    assert run.files() == {"sub/a.json": tmp_path / "sub" / "a.json"}


def test_frame_words_and_first_difference() -> None:
    msgs = [can.Message(arbitration_id=0x42, data=b"\x01\xab"),
            can.Message(arbitration_id=0x104, data=b"\x00"),
            can.Message(arbitration_id=0x43, data=b"")]
    words = frame_words(msgs, {0x42, 0x43})
    assert words == ["042#01AB", "043#"]
    assert first_difference(words, list(words)) is None
    assert first_difference(words, ["042#01AA", "043#"]) == "frame 0: 042#01AB != 042#01AA"
    assert first_difference(words, words[:1]).startswith("lengths differ: 2 != 1")


def test_an_fd_interface_gets_the_canfd_mtu_before_it_goes_up() -> None:
    text = init_script(["vcan.ko"], "/tmp/run", ["vcan0", "vcan3@fd"])
    assert "ip link add dev vcan0 type vcan && ip link set dev vcan0 up" in text
    assert ("ip link add dev vcan3 type vcan && ip link set dev vcan3 mtu 72 && "
            "ip link set dev vcan3 up") in text
    assert "vcan3@fd" not in text


def test_interface_specs_are_checked() -> None:
    from hil_bench.vmcan.interfaces import parse_interface

    assert parse_interface("vcan1") == ("vcan1", False)
    assert parse_interface("vcan3@fd") == ("vcan3", True)
    for bad in ("", "@fd", "vcan3@xl"):
        with pytest.raises(ValueError, match="NAME or NAME@fd"):
            parse_interface(bad)


def test_the_guest_runs_niced_under_the_default_scheduler(monkeypatch, fifo_allowed) -> None:
    """QEMU's child set-up: SCHED_OTHER whatever the parent runs under, then the niceness
    of ``$SPHERE_HIL_VM_NICE``; a bad value is refused before anything starts."""
    import os

    from can_protocol.hardening import hardened
    from hil_bench.vmcan.guest import _guest_priority, guest_nice

    monkeypatch.setenv("SPHERE_HIL_VM_NICE", "7")
    assert guest_nice() == 7
    for bad in ("-1", "20", "low"):
        monkeypatch.setenv("SPHERE_HIL_VM_NICE", bad)
        with pytest.raises(VmError, match="SPHERE_HIL_VM_NICE"):
            guest_nice()
    monkeypatch.setenv("SPHERE_HIL_VM_NICE", "5")
    with hardened(sched_fifo_priority=1):       # as a parent left under SCHED_FIFO
        child = subprocess.run(
            [sys.executable, "-c", "import os; print(os.sched_getscheduler(0), os.nice(0))"],
            preexec_fn=_guest_priority, capture_output=True, text=True, check=True)
    policy, nice = map(int, child.stdout.split())
    assert policy == os.SCHED_OTHER and nice >= 5
