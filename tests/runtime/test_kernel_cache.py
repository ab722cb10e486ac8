"""The kernel cache: keyed on the kernels' sources so that a changed callee cannot load
stale machine code; ``firmware-py precompile`` fills it and says so."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from firmware_py.cli import main
from firmware_py.kernel_cache import cache_key, resolve_base

ROOT = Path(__file__).resolve().parents[2]
DEMO = ROOT / "hil_bench" / "scenarios" / "hil_demo.toml"

CALLEE = """from numba import njit


@njit(cache=True)
def f(x):
    return x + {step}
"""
CALLER = """from numba import njit

from kpair.callee import f


@njit(cache=True)
def g(x):
    return f(x) * 2.0
"""
RUN = """import json, sys
from pathlib import Path
sys.path.insert(0, {tmp!r})
if {keyed!r}:
    from firmware_py.kernel_cache import configure
    configure({cache!r}, roots=(Path({tmp!r}) / "kpair",))
from kpair.caller import g
value = g(1.0)
print(json.dumps({{"value": value, "hits": sum(g.stats.cache_hits.values())}}))
"""


def _pair(tmp: Path, step: str) -> None:
    pkg = tmp / "kpair"
    pkg.mkdir(exist_ok=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "callee.py").write_text(CALLEE.format(step=step))
    (pkg / "caller.py").write_text(CALLER)


def _run(tmp: Path, cache: Path, keyed: bool) -> dict:
    env = {k: v for k, v in os.environ.items()
           if k not in ("NUMBA_CACHE_DIR", "FIRMWARE_PY_CACHE_DIR")}
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    if not keyed:
        env["NUMBA_CACHE_DIR"] = str(cache)
    code = RUN.format(tmp=str(tmp), keyed=keyed, cache=str(cache))
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.slow
@pytest.mark.parametrize("keyed", [False, True], ids=["numba-cache", "keyed-cache"])
def test_a_changed_callee_in_another_file(tmp_path: Path, keyed: bool) -> None:
    src = tmp_path / "src"
    src.mkdir()
    cache = tmp_path / "cache"
    _pair(src, "1.0")
    assert _run(src, cache, keyed) == {"value": 4.0, "hits": 0}      # compiled
    assert _run(src, cache, keyed) == {"value": 4.0, "hits": 1}      # loaded: it caches
    _pair(src, "2.0")                                                # only the callee
    after = _run(src, cache, keyed)
    if keyed:
        assert after == {"value": 6.0, "hits": 0}    # a fresh cache directory: recompiled
    else:
        # numba's own cache keys on the caller's file only: the old machine code is
        # loaded (the trap the keyed directory closes; if numba ever fixes it, this fails)
        assert after == {"value": 4.0, "hits": 1}


def test_the_key_follows_sources_and_cpu(tmp_path: Path, monkeypatch) -> None:
    _pair(tmp_path, "1.0")
    roots = (tmp_path / "kpair",)
    monkeypatch.setenv("NUMBA_CPU_NAME", "generic")
    key, files = cache_key(roots)
    assert files == 2                       # __init__.py does not use numba
    assert cache_key(roots)[0] == key
    monkeypatch.setenv("NUMBA_CPU_NAME", "cortex-a72")
    assert cache_key(roots)[0] != key
    monkeypatch.setenv("NUMBA_CPU_NAME", "generic")
    _pair(tmp_path, "2.0")
    key2 = cache_key(roots)[0]
    assert key2 != key
    # a plain module whose constant a kernel reads (frozen at compile time) counts too
    (tmp_path / "kpair" / "consts.py").write_text("OFFSET = 1.0\n")
    (tmp_path / "kpair" / "unrelated.py").write_text("X = 1\n")
    assert cache_key(roots)[0] == key2                 # not imported by a kernel module
    callee = tmp_path / "kpair" / "callee.py"
    callee.write_text("from kpair.consts import OFFSET\n" + callee.read_text())
    key3, files = cache_key(roots)
    assert files == 3
    (tmp_path / "kpair" / "consts.py").write_text("OFFSET = 2.0\n")
    key4 = cache_key(roots)[0]
    assert key4 != key3
    (tmp_path / "kpair" / "unrelated.py").write_text("X = 2\n")
    assert cache_key(roots)[0] == key4


def test_the_base_directory_settings_in_order(monkeypatch, tmp_path: Path) -> None:
    monkeypatch.delenv("FIRMWARE_PY_CACHE_DIR", raising=False)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "n"))
    assert resolve_base() == (tmp_path / "n", "NUMBA_CACHE_DIR")
    keyed = tmp_path / "n" / "0123456789abcdef"      # a child of a configured process
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(keyed))
    assert resolve_base()[0] == tmp_path / "n"
    monkeypatch.setenv("FIRMWARE_PY_CACHE_DIR", str(tmp_path / "f"))
    assert resolve_base() == (tmp_path / "f", "FIRMWARE_PY_CACHE_DIR")
    assert resolve_base(tmp_path / "c") == (tmp_path / "c", "--cache-dir")


def test_precompile_into_an_unwritable_directory_is_a_clear_error(tmp_path, capsys) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    rc = main(["precompile", "--config", str(DEMO), "--cache-dir", str(blocker / "cache")])
    err = capsys.readouterr().err
    assert rc == 2
    assert "kernel cache directory" in err and "not writable" in err


def test_precompile_of_a_bad_config_is_a_clear_error(tmp_path, capsys) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(DEMO.read_text().replace("rate_hz = 500.0", "rate_hz = -5.0"))
    rc = main(["precompile", "--config", str(bad)])
    assert rc == 2
    assert "runtime.rate_hz" in capsys.readouterr().err


@pytest.mark.slow
def test_precompile_fills_the_cache_a_fresh_process_loads(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items()
           if k not in ("NUMBA_CACHE_DIR", "FIRMWARE_PY_CACHE_DIR")}
    done = subprocess.run([sys.executable, "-m", "firmware_py.cli", "precompile", "--config",
                           str(DEMO), "--cache-dir", str(tmp_path)], env=env,
                          capture_output=True, text=True, timeout=1800, check=False)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    print(f"\n{result}")
    assert result["compiled"] > 10 and result["not_cacheable"] == 0
    assert result["fresh_process"]["compiled"] == 0
    assert result["fresh_process"]["loaded"] > 0
    assert Path(result["cache"]).parent == tmp_path
    assert any(Path(result["cache"]).rglob("*.nbi"))


def test_precompile_without_config_takes_only_what_the_controller_runs() -> None:
    # the default of `firmware-py precompile`: every shipped robot scenario, no hoop one
    from firmware_py.control.registry import load_controller_config
    from firmware_py.runtime.precompile import shipped_configs
    configs = shipped_configs()
    names = {p.name for p in configs}
    assert "hil_demo.toml" in names and "hil_demo_odrive.toml" in names
    assert not {"hoop.toml", "hoop_robot.toml", "hoop_sampled.toml"} & names
    for path in configs:
        assert load_controller_config(path).scenario.system == "ball", path
