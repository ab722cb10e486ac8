"""The aarch64 root (hil_bench.arm64): what it installs, and the cross-machine replay.

The replay test needs the root (about 700 MB; building it costs a debootstrap under
emulation, 3 min on an idle machine, and 2 min of pip): it runs where the root is
cached (``hil-bench arm64 check`` builds it) or with ``SPHERE_HIL_ARM64=build``, and is
skipped otherwise, saying so.
"""

from __future__ import annotations

import os
import tomllib
from importlib import metadata
from pathlib import Path

import pytest

from hil_bench.arm64.root import CHECKOUT, cache_root, host_requirements
from hil_bench.cli.main import main as cli_main


def test_root_gets_every_runtime_dependency_at_the_hosts_version() -> None:
    deps = tomllib.loads((CHECKOUT / "pyproject.toml").read_text())["project"]["dependencies"]
    reqs = host_requirements()
    assert len(reqs) == len(deps)
    for req in reqs:
        name, version = req.split("==")
        assert version == metadata.version(name)


def test_replay_needs_both_trace_and_config_or_neither(tmp_path: Path, capsys) -> None:
    trace = tmp_path / "t.log"
    trace.write_text("(0.000000) vcan0 123#00\n")
    assert cli_main(["arm64", "replay", "--trace", str(trace), "--out", str(tmp_path)]) == 2
    assert "give both --trace and --config" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:          # a trace that is not there: argparse
        cli_main(["arm64", "replay", "--trace", str(tmp_path / "nope.log"), "--config",
                  str(trace), "--out", str(tmp_path / "o")])
    assert exit_.value.code == 2 and "no such file" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_run_needs_a_command(tmp_path: Path, capsys) -> None:
    assert cli_main(["arm64", "run", "--out", str(tmp_path), "--"]) == 2
    assert "give a command" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.arm64
def test_demo_trace_replays_bit_exact_on_aarch64(tmp_path: Path) -> None:
    """docs/traces.md: the demo's trace, recorded on this machine, replayed into a
    controller built on aarch64 (qemu-user): every torque frame identical."""
    if not (cache_root() / "root" / ".complete").exists() and \
            os.environ.get("SPHERE_HIL_ARM64") != "build":
        pytest.skip(f"no aarch64 root in {cache_root()} (hil-bench arm64 check builds it)")
    from hil_bench.arm64.replay import cross_replay

    result = cross_replay(tmp_path)
    assert result["root_machine"] == "aarch64"
    for side in ("host", "aarch64"):
        v = result[side]
        assert v["bit_exact"], v
        assert v["compared"] > 10_000 and v["mismatched"] == 0 and v["missing"] == 0
    assert result["host"]["compared"] == result["aarch64"]["compared"]
