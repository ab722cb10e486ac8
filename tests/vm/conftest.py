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
MOTEUS_SCENARIO = ROOT / "hil_bench" / "scenarios" / "hil_demo_moteus.toml"
CUBEMARS_SCENARIO = ROOT / "hil_bench" / "scenarios" / "hil_demo_cubemars.toml"
DURATION_S = "0.4"  # plant time of the lock-step runs: 201 control steps at 500 Hz
BOOT_ALLOWANCE_S = 240  # of a batch's host timeout, kept for the boot and the results
GUEST_NICE = 19  # the guests and their host-side reference runs yield to the other tests
# the one batch: its process pairs' caps (guest_cases.py), the kernel and runtime cases and
# the CubeMars pair on what is left, and the boot
BATCH_TIMEOUT_S = 3000


# With the suite spread over the cores (pytest-xdist), the guest's busy virtual CPUs would
# take the time of the real-time and subprocess tests running on the other worker; niced,
# the guest runs on what they leave (it is never timing-critical under TCG).
os.environ.setdefault("SPHERE_HIL_VM_NICE", str(GUEST_NICE))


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
        timeout=600, check=False, preexec_fn=lambda: os.nice(GUEST_NICE),
    )
    return {"rc": done.returncode, "output": done.stdout + done.stderr,
            "trace": out / "trace.log"}


def _numba_env() -> dict[str, str]:
    """Portable machine code (no host-specific CPU features) so the guest can load what
    the host compiled; the cache persists beside the guest's kernel between sessions,
    and matplotlib's font cache too (the bench CLI imports it): built once on the host."""
    from hil_bench.vmcan import cache_dir

    persistent = cache_dir() / "numba"
    persistent.mkdir(parents=True, exist_ok=True)
    return {"NUMBA_CACHE_DIR": str(persistent), "NUMBA_CPU_NAME": "generic",
            "MPLCONFIGDIR": str(cache_dir() / "mpl")}


def _guest_batch(run_dir: Path, cases: list[str], label: str, timeout_s: float,
                 interfaces: tuple[str, ...] = ("vcan0", "vcan1", "vcan2")) -> dict:
    """Boot a kernel with vcan0..vcan2 up and run ``cases`` of ``guest_cases.py`` (all of
    its default cases when empty) in one Python process; the case results, parsed."""
    from hil_bench.vmcan import AssetsError, VmError, run_with_vcan

    results = run_dir / "out" / "results.json"
    host = _numba_env()
    shutil.copytree(host["NUMBA_CACHE_DIR"], run_dir / "numba")
    if Path(host["MPLCONFIGDIR"]).exists():
        shutil.copytree(host["MPLCONFIGDIR"], run_dir / "mpl")
    guest_env = {
        "NUMBA_CACHE_DIR": str(run_dir / "numba"),  # must be writable for numba to use it
        "NUMBA_CPU_NAME": "generic",
        "MPLCONFIGDIR": str(run_dir / "mpl"),
        "VMCAN_SCENARIO": str(SCENARIO),
        "VMCAN_DURATION": DURATION_S,
        "VMCAN_ODRIVE_SCENARIO": str(ODRIVE_SCENARIO),
        "VMCAN_MOTEUS_SCENARIO": str(MOTEUS_SCENARIO),
        "VMCAN_CUBEMARS_SCENARIO": str(CUBEMARS_SCENARIO),
        # the controller and emulator processes forked off one interpreter that imported
        # their modules once (guest_cases.py, batch_server.py, forkserver.py): an
        # interpreter start that imports them costs 30-50 s under TCG; "0" starts each
        # one fresh
        "VMCAN_FORK_SERVER": os.environ.get("SPHERE_HIL_VM_FORK_SERVER", "1"),
        # the checkout the host's tests import (a worktree before the editable install's)
        **({"PYTHONPATH": os.environ["PYTHONPATH"]} if os.environ.get("PYTHONPATH") else {}),
        # the guest's own budget, under the host's timeout so the results are written: the
        # host's limit also covers the boot (a minute or two under TCG on a loaded machine)
        "VMCAN_BATCH_BUDGET_S": str(int(timeout_s - BOOT_ALLOWANCE_S)),
    }
    try:
        run = run_with_vcan(
            [sys.executable, str(HERE / "guest_cases.py"), "--out", str(results), *cases],
            interfaces=interfaces,
            run_dir=run_dir,
            env=guest_env,
            cwd=str(ROOT),
            timeout_s=timeout_s,
        )
    except (AssetsError, VmError) as exc:
        if not results.exists():
            unavailable(str(exc))
        # over the host's limit after some cases were done: theirs are kept, and the
        # others fail with what the guest printed (not one error for the whole batch)
        printed = run_dir / ".vmcan" / "output.txt"
        output = printed.read_text(errors="replace") if printed.exists() else ""
        sys.stderr.write(f"\nvmcan {label}: {exc}\n{output}\n")
        return {"run": None, "output": f"{exc}\nguest output:\n{output}",
                "cases": json.loads(results.read_text())}
    sys.stderr.write(
        f"\nvmcan {label}: backend={run.backend} wall={run.wall_s:.1f}s boot={run.boot_s} "
        f"rc={run.returncode}\n{run.output}\n"
    )
    if not results.exists():
        pytest.fail(f"the {label} batch wrote no results (rc {run.returncode}):\n{run.output}")
    return {"run": run, "output": run.output, "cases": json.loads(results.read_text())}


def _run_dir(tmp_path_factory: pytest.TempPathFactory, name: str) -> Path:
    keep = os.environ.get("SPHERE_HIL_VM_RUN_DIR")  # keep the run's files for inspection
    if not keep:
        return tmp_path_factory.mktemp(name)
    path = Path(keep) / name
    shutil.rmtree(path, ignore_errors=True)
    path.mkdir(parents=True)
    return path


@pytest.fixture(scope="session")
def vm_reference(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """The native scenario's in-process reference run on the host, once for both batches
    that compare with it (it also fills the numba cache the guest loads: compiling the
    kernels under TCG takes many minutes)."""
    return _reference_run(_run_dir(tmp_path_factory, "vmcan_reference"), _numba_env())


@pytest.fixture(scope="session")
def vm_reference_cubemars(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """The CubeMars scenario's in-process reference run on the host (it also compiles that
    drive family's kernels into the cache the guest loads)."""
    return _reference_run(_run_dir(tmp_path_factory, "vmcan_reference_cubemars"),
                          _numba_env(), CUBEMARS_SCENARIO, "reference_cubemars")


@pytest.fixture(scope="session")
def vm_batch(tmp_path_factory: pytest.TempPathFactory, vm_reference: dict,
             vm_reference_cubemars: dict) -> dict:
    """Every in-guest case in one guest, after the host's reference runs: the kernel cases,
    the runtime cases beside the native lock-step process pair, then the ODrive, moteus
    (on an FD-MTU vcan) and CubeMars pairs and the real-time pair, one after the other.
    They were two and three guests: each one boot and one import of the whole stack more
    (100-120 s under TCG)."""
    run_dir = _run_dir(tmp_path_factory, "vmcan")
    reference_odrive = _reference_run(run_dir, _numba_env(), ODRIVE_SCENARIO,
                                      "reference_odrive")
    reference_moteus = _reference_run(run_dir, _numba_env(), MOTEUS_SCENARIO,
                                      "reference_moteus")
    batch = _guest_batch(run_dir, [], "cases", timeout_s=BATCH_TIMEOUT_S,
                         interfaces=("vcan0", "vcan1", "vcan2", "vcan3@fd"))
    return {**batch, "reference": vm_reference, "reference_cubemars": vm_reference_cubemars,
            "reference_odrive": reference_odrive, "reference_moteus": reference_moteus}


def _case_of(batch: dict, name: str) -> dict:
    entry = batch["cases"].get(name)
    if entry is None:
        pytest.fail(f"case {name!r} did not run; batch output:\n{batch['output']}")
    if not entry["ok"]:
        pytest.fail(f"case {name!r} raised in the guest:\n{entry['error']}")
    return entry["data"]


@pytest.fixture
def vm_case(vm_batch: dict):
    """``vm_case(name)`` -> that case's data; fails with the in-guest traceback if it broke."""
    return lambda name: _case_of(vm_batch, name)
