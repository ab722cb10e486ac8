"""A trace recorded on this machine, replayed into a controller built on aarch64.

:func:`cross_replay` records the demo (``hil-bench demo``, lock-step, its default
scenario) here unless a trace is given, replays it with ``hil-bench replay --json`` on
this host and in the arm64 root (:mod:`hil_bench.arm64.root`, qemu-user), and returns
both verdicts: frames compared and mismatched, the first divergence. A bit-exact replay
there means the controller's path (decode, EKF, law, encode) gives the same bits on
the other architecture.
"""

from __future__ import annotations

import json
import platform
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from hil_bench.arm64.root import CHECKOUT, run_in_root

__all__ = ["cross_replay", "VERDICT_KEYS"]

#: what of ``hil-bench replay --json`` the verdict keeps
VERDICT_KEYS = ("bit_exact", "compared", "matched", "mismatched", "missing", "extra",
                "cut_at_end", "ticks", "per_message", "max_abs_diff", "first",
                "final_state", "final_fault_reason", "wall_s")


def _verdict(stdout: str) -> dict[str, Any]:
    data = json.loads(stdout[stdout.index("{"):])
    return {k: data.get(k) for k in VERDICT_KEYS}


def _record_demo(out: Path) -> tuple[Path, Path]:
    """The demo's trace and its scenario file, recorded on this host."""
    config = out / "demo.toml"
    cli = [sys.executable, "-m", "hil_bench.cli.main", "demo"]
    subprocess.run([*cli, "--dump-config", str(config)], check=True, cwd=CHECKOUT)
    done = subprocess.run([*cli, "--config", str(config), "--out", str(out / "demo")],
                          capture_output=True, text=True, check=False, cwd=CHECKOUT)
    trace = out / "demo" / "trace.log"
    if not trace.exists():
        raise RuntimeError(f"the demo wrote no trace (rc {done.returncode}):\n{done.stderr}")
    return trace, config


def cross_replay(out: Path, trace: Path | None = None, config: Path | None = None,
                 timeout_s: float = 3600.0) -> dict[str, Any]:
    """Replay ``trace`` (default: a fresh demo recording) into a controller of ``config``
    on this host and on aarch64; ``out`` receives the files. Returns
    ``{"host": verdict, "aarch64": verdict, "machines": ..., "same_bits": bool}``."""
    out = out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    if trace is None:
        trace, config = _record_demo(out)
    elif config is None:
        raise ValueError("a given trace needs the scenario file it was recorded with")
    shutil.copy(trace, out / "trace.log")
    shutil.copy(config, out / "config.toml")
    args = ["replay", "trace.log", "--config", "config.toml", "--json"]
    t0 = time.monotonic()
    host = subprocess.run([sys.executable, "-m", "hil_bench.cli.main", *args], cwd=out,
                          capture_output=True, text=True, check=False)
    host_s = time.monotonic() - t0
    t0 = time.monotonic()
    arm = run_in_root(["/bin/sh", "-c", "cd /out && python -m hil_bench.cli.main "
                       + " ".join(args) + " ; uname -m >&2"], out, timeout_s=timeout_s)
    arm_s = time.monotonic() - t0
    result: dict[str, Any] = {"trace": str(trace), "config": str(config),
                              "host_machine": platform.machine(),
                              "root_machine": arm.stderr.strip().splitlines()[-1]
                              if arm.stderr.strip() else None,
                              "host_wall_s": round(host_s, 1), "root_wall_s": round(arm_s, 1)}
    for name, done in (("host", host), ("aarch64", arm)):
        try:
            result[name] = _verdict(done.stdout)
        except ValueError:
            result[name] = {"bit_exact": False, "error": (done.stdout + done.stderr)[-3000:]}
    result["same_bits"] = bool(result["host"].get("bit_exact")
                               and result["aarch64"].get("bit_exact"))
    (out / "verdict.json").write_text(json.dumps(result, indent=2, default=str))
    return result
