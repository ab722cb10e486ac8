"""The per-period moteus frame work: the project's codec against the moteus package, side
by side in one process (JSON lines; read the ratio, not the digits).

* ``command``: one torque command with its query (``TorqueCommand.data``) against
  ``moteus.Controller.make_position(..., query=True).data`` (same bytes, tests/protocol);
* ``reply``: one reply to the state (``parse_state``) against ``moteus.parse_registers``.

Each variant runs ``--batch`` calls per sample, interleaved for ``--rounds`` rounds;
p50 per call of the thread's CPU time. Usage: ``python benchmarks/bench_moteus_codec.py``.
"""

from __future__ import annotations

import argparse
import json
import time

import moteus
import moteus.multiplex as mp

import can_protocol.moteus as mo


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=200)
    ap.add_argument("--batch", type=int, default=200)
    args = ap.parse_args()
    ours_cmd = mo.TorqueCommand(0.28, 0.05)
    pr = moteus.PositionResolution()
    pr.kp_scale = pr.kd_scale = mp.INT8
    qr = moteus.QueryResolution()
    qr.voltage = qr.temperature = mp.IGNORE
    ctl = moteus.Controller(1, position_resolution=pr, query_resolution=qr)
    reply = mo.pad_fd(mo.reply_data(mo.State(10, 0.3, -1.2, 0.05, 0)))
    variants = {
        "command_ours": lambda: ours_cmd.data(0.123),
        "command_package": lambda: ctl.make_position(
            feedforward_torque=0.123, kp_scale=0.0, kd_scale=0.0, maximum_torque=0.28,
            watchdog_timeout=0.05, query=True).data,
        "reply_ours": lambda: mo.parse_state(reply),
        "reply_package": lambda: moteus.parse_registers(reply),
    }
    samples: dict[str, list[float]] = {k: [] for k in variants}
    for _ in range(args.rounds):
        for name, fn in variants.items():
            t0 = time.thread_time_ns()
            for _ in range(args.batch):
                fn()
            samples[name].append((time.thread_time_ns() - t0) / args.batch / 1e3)
    p50 = {k: sorted(v)[len(v) // 2] for k, v in samples.items()}
    for what in ("command", "reply"):
        print(json.dumps({"name": what, "ours_us_p50": round(p50[f"{what}_ours"], 3),
                          "package_us_p50": round(p50[f"{what}_package"], 3),
                          "ratio": round(p50[f"{what}_package"] / p50[f"{what}_ours"], 1)}))


if __name__ == "__main__":
    main()
