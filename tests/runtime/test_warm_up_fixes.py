"""The controller's warm-up calls the kernels of the fix fusion and of the gyro's
re-acquisition, so that ``firmware-py precompile`` caches them and their first real call
(a delayed fix, a slip transient) does not compile inside a control period."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

SCENARIOS = Path(__file__).resolve().parents[2] / "hil_bench" / "scenarios"

_PROBE = """
import json, sys
from firmware_py.control.registry import load_controller_config
from firmware_py.estimation.fix_replay import replay_kernel
from firmware_py.estimation.reacquire import gyro_reacquire_kernel
from firmware_py.runtime.core import ControllerCore
core = ControllerCore(load_controller_config(sys.argv[1]))
est = core.estimator
print(json.dumps({"replay": len(replay_kernel.signatures),
                  "reacquire": len(gyro_reacquire_kernel.signatures),
                  "mode": est.replay, "accepted": est.fix_status().accepted,
                  "reacquired": est.health().gyro_reacquired}))
"""


@pytest.mark.slow
def test_warm_up_covers_the_replay_and_the_reacquisition() -> None:
    # a fresh interpreter: no other test has called the kernels before the build
    out = subprocess.run([sys.executable, "-c", _PROBE, str(SCENARIOS / "hil_localizer.toml")],
                         capture_output=True, text=True, check=True, timeout=600)
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["replay"] >= 1 and got["reacquire"] >= 1
    assert got["mode"] == "compiled"
    # the core's own estimator is untouched by the warm-up's scratch copy
    assert got["accepted"] == 0 and got["reacquired"] == 0
