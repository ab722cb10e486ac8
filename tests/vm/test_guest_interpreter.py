"""The guest runs the interpreter the caller runs with, wherever it is installed.

The guest mounts its own tmpfs on ``/tmp`` and ``/run``; a virtual environment there (and
any ``sys.path`` entry there) must be bound back at its own path
(``hil_bench.vmcan.visible``), or every command fails with ``/usr/bin/env: '<venv>/bin/
python': No such file or directory``. This boots a guest of its own (10-30 s).
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

pytestmark = pytest.mark.vm

ROOT = Path(__file__).resolve().parents[2]

#: run on the host by the venv's interpreter: one guest command, its result as JSON
_HOST_SCRIPT = """
import json, sys
from hil_bench.vmcan import AssetsError, VmError, run_with_vcan
probe = ("import sys, vmcan_marker; "
         "print('guest', sys.executable, sys.prefix, vmcan_marker.TOKEN)")
try:
    run = run_with_vcan([sys.executable, "-c", probe], interfaces=("vcan0",),
                        timeout_s=300)
except (AssetsError, VmError) as exc:
    print(json.dumps({"unavailable": str(exc)}))
else:
    print(json.dumps({"rc": run.returncode, "output": run.output, "backend": run.backend,
                      "exe": sys.executable, "prefix": sys.prefix}))
"""


def _venv_under_tmp(base: Path) -> Path:
    """A virtual environment under ``base`` that sees what this interpreter sees (its
    site directories, through a ``.pth`` file), plus a module in a directory of its own
    under /tmp, outside the venv and the checkout, on ``sys.path`` by the same file."""
    venv = base / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", "--system-site-packages",
                    str(venv)], check=True, timeout=120)
    marker = base / "extra"
    marker.mkdir()
    (marker / "vmcan_marker.py").write_text("TOKEN = 'outside-the-venv'\n")
    python = venv / "bin" / "python"
    site = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_path("
                           "'purelib'))"], check=True, capture_output=True, text=True,
                          timeout=60).stdout.strip()
    dirs = [p for p in sys.path if p and Path(p).is_absolute() and Path(p).is_dir()]
    lines = [f"import site; site.addsitedir({d!r})" for d in dirs] + [str(marker)]
    (Path(site) / "zz_vmcan_test.pth").write_text("\n".join(lines) + "\n")
    return python


def test_guest_runs_a_venv_and_a_path_entry_under_tmp(no_vcan) -> None:
    with tempfile.TemporaryDirectory(dir="/tmp", prefix="vmcan-venv-") as base:
        python = _venv_under_tmp(Path(base))
        # no short limit: the guest lock may be held by another session's guest for
        # many minutes; the guest itself is limited to 300 s once booted
        done = subprocess.run([str(python), "-c", _HOST_SCRIPT], cwd=ROOT, capture_output=True,
                              text=True, timeout=3600, check=False)
        assert done.returncode == 0, done.stderr
        result = json.loads(done.stdout.strip().splitlines()[-1])
        if "unavailable" in result:
            no_vcan(result["unavailable"])
        assert result["exe"] == str(python)  # the host side really ran the venv
        assert result["rc"] == 0, result["output"]
        assert f"guest {python} {result['prefix']} outside-the-venv" in result["output"]
