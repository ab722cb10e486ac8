"""The guest batch's time limits, without a guest: each sequential case runs under its own
cap, and a batch that overruns the host's limit still hands back the cases it finished."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

from hil_bench.vmcan import VmError

HERE = Path(__file__).parent


@pytest.fixture
def guest_cases(monkeypatch):
    """The guest's batch script, imported as the guest runs it (its directory on the path)."""
    monkeypatch.syspath_prepend(str(HERE))
    import guest_cases as module

    return module


def test_each_sequential_case_gets_its_own_cap(tmp_path: Path, monkeypatch,
                                               guest_cases) -> None:
    given: dict[str, float] = {}

    def fake(name: str, timeout_s: float) -> dict:
        given[name] = timeout_s
        if name == "lockstep_odrive":
            raise TimeoutError("still running")
        return {"done": name}

    monkeypatch.setattr(guest_cases, "_sequential", fake)
    monkeypatch.setenv("VMCAN_BATCH_BUDGET_S", "100000")
    out = tmp_path / "results.json"
    assert guest_cases.main(["--out", str(out), "lockstep_odrive", "lockstep_moteus",
                             "realtime_processes"]) == 0
    assert given == {name: guest_cases.SEQUENTIAL_CAP_S[name] for name in given}
    assert set(given) == {"lockstep_odrive", "lockstep_moteus", "realtime_processes"}
    results = json.loads(out.read_text())
    assert not results["lockstep_odrive"]["ok"] and "still running" in \
        results["lockstep_odrive"]["error"]
    assert results["lockstep_moteus"] == {"ok": True, "data": {"done": "lockstep_moteus"},
                                          "seconds": results["lockstep_moteus"]["seconds"]}


def test_the_caps_fit_in_the_batch(guest_cases) -> None:
    conftest = _load_conftest()
    assert sum(guest_cases.SEQUENTIAL_CAP_S.values()) + conftest.BOOT_ALLOWANCE_S \
        <= conftest.BATCH_TIMEOUT_S


def _load_conftest():
    spec = importlib.util.spec_from_file_location("vm_conftest_under_test", HERE / "conftest.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _host_cache_in(root: Path, conftest, monkeypatch) -> None:
    """The batch's host-side caches (numba, matplotlib) under ``root``, not the user's."""
    (root / "numba").mkdir(parents=True)
    monkeypatch.setattr(conftest, "_numba_env", lambda: {
        "NUMBA_CACHE_DIR": str(root / "numba"), "NUMBA_CPU_NAME": "generic",
        "MPLCONFIGDIR": str(root / "mpl")})


def test_a_batch_over_the_host_limit_keeps_the_finished_cases(tmp_path: Path,
                                                               monkeypatch) -> None:
    import hil_bench.vmcan as vmcan

    conftest = _load_conftest()
    _host_cache_in(tmp_path / "cache", conftest, monkeypatch)
    run_dir = tmp_path / "run"

    def overran(argv, *, run_dir, env, **_kw):
        (run_dir / "out").mkdir(parents=True, exist_ok=True)
        (run_dir / "out" / "results.json").write_text(json.dumps(
            {"lockstep_odrive": {"ok": True, "data": {"steps": 201}, "seconds": 226.0}}))
        (run_dir / ".vmcan").mkdir(exist_ok=True)
        (run_dir / ".vmcan" / "output.txt").write_text("case lockstep_odrive: ok 226.0 s\n")
        assert int(env["VMCAN_BATCH_BUDGET_S"]) == 1800 - conftest.BOOT_ALLOWANCE_S
        raise VmError("guest timed out after 1800 s; console tail:\nvmcan: guest up")

    monkeypatch.setattr(vmcan, "run_with_vcan", overran)
    run_dir.mkdir()
    batch = conftest._guest_batch(run_dir, ["lockstep_odrive", "lockstep_moteus"], "pairs",
                                  timeout_s=1800)
    assert conftest._case_of(batch, "lockstep_odrive") == {"steps": 201}
    with pytest.raises(pytest.fail.Exception) as failed:
        conftest._case_of(batch, "lockstep_moteus")
    message = str(failed.value)
    assert "'lockstep_moteus' did not run" in message
    assert "timed out after 1800 s" in message and "case lockstep_odrive: ok" in message


def test_a_batch_with_no_results_is_unavailable(tmp_path: Path, monkeypatch) -> None:
    import hil_bench.vmcan as vmcan

    conftest = _load_conftest()
    _host_cache_in(tmp_path, conftest, monkeypatch)
    monkeypatch.setenv("CI", "true")

    def no_guest(argv, **_kw):
        raise VmError("no kernel image")

    monkeypatch.setattr(vmcan, "run_with_vcan", no_guest)
    (tmp_path / "run").mkdir()
    with pytest.raises(pytest.fail.Exception, match="need a kernel with vcan: no kernel image"):
        conftest._guest_batch(tmp_path / "run", [], "cases", timeout_s=900)
