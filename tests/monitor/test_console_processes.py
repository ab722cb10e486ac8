"""The console as a process of its own beside the real-time pair, as a user runs them:
``hil-bench emulate --realtime``, ``firmware-py run --realtime --record`` and
``firmware-py monitor`` (tmux) on one ``udp_multicast`` bus (no vcan needed).

Not a timing test (``benchmarks/bench_monitor.py --only realtime`` measures how much the
console delays the controller): it checks what holds however loaded the machine is. The
console decodes the bus for the whole run; the controller sends its torque frames at
its period or slower but never stops (bound: a tenth of 500 Hz); its trace holds each of
its own frames once (none looped back as received) and every frame in stamp order.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import can
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from realtime_processes import pair_run, udp_multicast_available  # noqa: E402

import can_protocol as cp  # noqa: E402
from can_protocol.ids import split_frame_id  # noqa: E402
from hil_bench.hil.setup import DEFAULT_SCENARIO_PATH  # noqa: E402

pytestmark = pytest.mark.slow


def test_the_console_process_decodes_the_realtime_pair_and_the_controller_goes_on(
        tmp_path) -> None:
    if not udp_multicast_available():
        pytest.skip("udp_multicast does not deliver between sockets on this host")
    if shutil.which("tmux") is None:
        pytest.skip("tmux is not installed")
    config = tmp_path / "realtime.toml"
    config.write_text(DEFAULT_SCENARIO_PATH.read_text().replace("plant_hz = 2000.0",
                                                                "plant_hz = 500.0"))
    row = pair_run(config, 4.0, True, tmp_path)
    print(row)
    assert row["controller_rc"] == 0
    assert row["console_frames"] is not None and row["console_frames"] > 1000
    assert row["console_nice"] == 10                  # the console's default --nice
    assert row["sent_per_function"]["TORQUE_CMD"] > 0
    assert row["torque_frames_per_s"] > 50.0
    assert row["sent_per_function"]["CONTROLLER_STATUS"] >= 30       # 10 Hz over 4 s
    assert row["received"] > 1000                                    # the emulator's
    frames = list(can.LogReader(str(next(tmp_path.glob("ctl-*.log")))))
    cfg = cp.BusConfig()
    own = {cp.Function.TORQUE_CMD, cp.Function.CONTROLLER_STATUS,
           cp.Function.CONTROLLER_TIMING}
    looped = [m for m in frames if m.is_rx
              and (split_frame_id(cfg, m.arbitration_id) or (None,))[0] in own]
    assert looped == []
    stamps = [m.timestamp for m in frames]
    assert all(b >= a for a, b in zip(stamps, stamps[1:], strict=False))
    assert row["recording_out_of_order"] == 0 and row["recording_forced"] == 0
