"""One kernel with SocketCAN per test session: every in-guest case runs in a single batch.

The guest (or native vcan) is booted once, runs ``guest_cases.py`` (all cases, one
Python process) and hands back ``results.json`` plus the files the cases wrote; the
host-side tests then assert on those results.  Without a kernel with vcan the tests
are skipped locally and FAIL under ``CI=true``.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).parent
ROOT = HERE.parents[1]
SCENARIO = ROOT / "hil_bench" / "scenarios" / "ball_robot.toml"
ODRIVE_SCENARIO = ROOT / "hil_bench" / "scenarios" / "hil_demo_odrive.toml"
DURATION_S = "0.4"  # plant time of the lock-step runs: 201 control steps at 500 Hz


def _in_ci() -> bool:
    return os.environ.get("CI", "").lower() in ("1", "true", "yes")


def unavailable(reason: str) -> None:
    """Skip locally, fail in CI: a missing VM or vcan must never pass CI silently."""
    if _in_ci():
        pytest.fail(f"SocketCAN tests need a kernel with vcan: {reason}", pytrace=False)
    pytest.skip(f"no kernel with vcan: {reason}")


@pytest.fixture
def no_vcan():
    """``no_vcan(reason)``: :func:`unavailable` for tests that boot their own guest."""
    return unavailable


def _reference_run(run_dir: Path, numba_env: dict[str, str], scenario: Path = SCENARIO,
                   name: str = "reference") -> dict:
    """The scenario over python-can's in-process virtual bus (``hil-bench demo``, lock-step)
    on the host.  It also fills the numba cache the guest loads: compiling the
    controller's kernels under TCG would take many minutes."""
    out = run_dir / name
    done = subprocess.run(
        [sys.executable, "-m", "hil_bench.cli.main", "demo", "--config", str(scenario),
         "--duration", DURATION_S, "--out", str(out)],
        env={**os.environ, **numba_env}, cwd=ROOT, capture_output=True, text=True,
        timeout=600, check=False,
    )
    return {"rc": done.returncode, "output": done.stdout + done.stderr,
            "trace": out / "trace.log"}


@pytest.fixture(scope="session")
def vm_batch(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """Run every case of ``guest_cases.py`` once on a kernel with vcan0 and vcan1 up."""
    from hil_bench.vmcan import AssetsError, VmError, cache_dir, run_with_vcan

    keep = os.environ.get("SPHERE_HIL_VM_RUN_DIR")  # keep the run's files for inspection
    if keep:
        shutil.rmtree(keep, ignore_errors=True)
        Path(keep).mkdir(parents=True)
    run_dir = Path(keep) if keep else tmp_path_factory.mktemp("vmcan")
    results = run_dir / "out" / "results.json"
    # Portable machine code (no host-specific CPU features) so the guest can load what
    # the host compiled; the cache persists beside the guest's kernel between sessions.
    persistent = cache_dir() / "numba"
    persistent.mkdir(parents=True, exist_ok=True)
    # matplotlib's font cache too (the bench CLI imports it): built once on the host.
    mpl = cache_dir() / "mpl"
    reference = _reference_run(run_dir, {"NUMBA_CACHE_DIR": str(persistent),
                                         "NUMBA_CPU_NAME": "generic",
                                         "MPLCONFIGDIR": str(mpl)})
    reference_odrive = _reference_run(
        run_dir, {"NUMBA_CACHE_DIR": str(persistent), "NUMBA_CPU_NAME": "generic",
                  "MPLCONFIGDIR": str(mpl)}, ODRIVE_SCENARIO, "reference_odrive")
    shutil.copytree(persistent, run_dir / "numba")
    if mpl.exists():
        shutil.copytree(mpl, run_dir / "mpl")
    guest_env = {
        "NUMBA_CACHE_DIR": str(run_dir / "numba"),  # must be writable for numba to use it
        "NUMBA_CPU_NAME": "generic",
        "MPLCONFIGDIR": str(run_dir / "mpl"),
        "VMCAN_SCENARIO": str(SCENARIO),
        "VMCAN_DURATION": DURATION_S,
        "VMCAN_ODRIVE_SCENARIO": str(ODRIVE_SCENARIO),
    }
    try:
        run = run_with_vcan(
            [sys.executable, str(HERE / "guest_cases.py"), "--out", str(results)],
            interfaces=("vcan0", "vcan1", "vcan2"),
            run_dir=run_dir,
            env=guest_env,
            cwd=str(ROOT),
            # the native and the ODrive lock-step process pairs run one after the other
            timeout_s=900,
        )
    except (AssetsError, VmError) as exc:
        unavailable(str(exc))
    sys.stderr.write(
        f"\nvmcan: backend={run.backend} wall={run.wall_s:.1f}s boot={run.boot_s} "
        f"rc={run.returncode}\n{run.output}\n"
    )
    if not results.exists():
        pytest.fail(f"the case batch wrote no results (rc {run.returncode}):\n{run.output}")
    return {"run": run, "cases": json.loads(results.read_text()), "reference": reference,
            "reference_odrive": reference_odrive}


@pytest.fixture
def vm_case(vm_batch: dict):
    """``vm_case(name)`` -> that case's data; fails with the in-guest traceback if it broke."""

    def get(name: str) -> dict:
        entry = vm_batch["cases"].get(name)
        if entry is None:
            pytest.fail(f"case {name!r} did not run; batch output:\n{vm_batch['run'].output}")
        if not entry["ok"]:
            pytest.fail(f"case {name!r} raised in the guest:\n{entry['error']}")
        return entry["data"]

    return get
