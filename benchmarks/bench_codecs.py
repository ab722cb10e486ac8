"""Speed of the hot-path codecs against cantools on the same frames (JSON lines).

For each per-period frame, on the same 16 payloads (consecutive alive counters):

* ``cantools_decode_message_<frame>``: ``Database.decode_message(frame_id, data)``, which
  does no E2E, DLC or range check.
* ``cantools_checked_decode_<frame>``: the checks our decoder does, done with cantools:
  the DLC, the CRC with cantools' profile-2 helper (``check_profile2_crc``),
  ``decode_message`` and every signal against its DBC range and value table.
* ``decode_<frame>``: our generated decoder (``CODECS[f].decode``, what ``Receiver`` and
  ``decode_payload`` call): DLC, CRC, range / value-table checks. Carries
  ``ratio_vs_cantools`` (a) and ``ratio_vs_cantools_checked`` (b), each the p50 of the
  cantools line divided by ours, and ``met`` (a >= 5).
* ``decode_api_<frame>``: the same through the public wrapper (``cp.decode_encoder``...).
* ``receiver_decode_<frame>``: the full ``Receiver.decode`` (frame format, id lookup,
  DLC, the decoder, alive counter) on ``can.Message`` objects.
* ``cantools_encode_message_<frame>`` and ``encode_<frame>`` (the public encoder).

Method: each sample is one batch of ``--batch`` calls in a compiled loop (no lambda
between the loop and the call); all variants of a frame run one batch each per round,
interleaved in a rotating order, for ``--rounds`` rounds, so a change of machine load
hits them alike and no variant always runs in the caches left by the same neighbour.
p50/p99 are over the batches, per call. The default clock is the thread's CPU time
(``time.thread_time_ns``), which leaves out the time the process is preempted by
others on a shared machine; ``--clock wall`` uses ``perf_counter_ns``. The clock's own
reading cost is measured and subtracted; the loop's cost is not (it is in every line
alike, ``harness_loop`` shows it).

Goals (floors of ratio (a), per frame): 5x for the frames on the robot's bus (the
``"robot"`` schedule of :mod:`can_protocol.budget`: torque commands, encoders, gyro,
accel), 4x for the HIL-only lock-step frames Step and StepDone, which keep their E2E
protection (CRC and alive counter) at the price of a cheaper cantools baseline (two
signals) -- the decision is recorded in docs/protocol.md. The last lines,
``decode_ratio_min`` and ``decode_checked_ratio_min``, give the frame with the smallest
ratio relative to its goal, with that frame's goal, and ``met`` = every frame at or above
its own goal.

Run: ``nice -n 5 python benchmarks/bench_codecs.py [--rounds 600] [--batch 64]``
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections.abc import Callable
from typing import Any

import cantools
from cantools.autosar.end_to_end import check_profile2_crc

import can_protocol as cp
from can_protocol.budget import PER_PERIOD

CFG = cp.BusConfig()
GOAL_ROBOT_BUS = 5.0
GOAL_HIL_ONLY = 4.0
E2E_SIGNALS = ("E2E_CRC", "E2E_Counter")


def goal(function: cp.Function) -> float:
    """Floor of the decode ratio against ``decode_message`` for ``function`` (module
    docstring): 5x on the robot's bus, 4x for the HIL-only lock-step frames."""
    return GOAL_ROBOT_BUS if function in PER_PERIOD["robot"] else GOAL_HIL_ONLY


def _loop(call: str, over: str, **names: Any) -> Callable[[], None]:
    """A compiled batch loop ``for x in <over>: <call>`` with ``names`` as globals
    (how ``timeit`` builds its loop: no extra Python call per iteration)."""
    src = f"def run():\n    for x in {over}:\n        {call}\n"
    namespace = dict(names)
    exec(compile(src, "<bench loop>", "exec"), namespace)
    return namespace["run"]


def _cantools_checked(db, msg, did: int, frames: list[bytes]) -> Callable[[], None]:
    """decode_message plus our decoder's checks, done with cantools (module docstring)."""
    fid, dlc, decode = msg.frame_id, msg.length, db.decode_message
    bounds = [(s.name, s.minimum, s.maximum,
               None if not s.choices else frozenset(int(k) for k in s.choices))
              for s in msg.signals if s.name not in E2E_SIGNALS]

    def run() -> None:
        for d in frames:
            if len(d) != dlc:
                raise ValueError("dlc")
            if not check_profile2_crc(d, did):
                raise ValueError("crc")
            values = decode(fid, d, decode_choices=False)
            for name, lo, hi, codes in bounds:
                v = values[name]
                if not lo <= v <= hi or (codes is not None and v not in codes):
                    raise ValueError(name)
    return run


def _cases(batch: int):
    """(name, function, node, messages, encoder call) per hot frame; messages carry
    consecutive counters, repeated to one batch, so the receiver sees steps of 1."""
    bench, ctrl = cp.Sender(CFG, own_node=CFG.bench), cp.Sender(CFG, own_node=CFG.controller)
    m0, imu = CFG.motors[0], CFG.imu
    makers = {
        "torque_cmd": (cp.Function.TORQUE_CMD, m0, lambda: ctrl.torque_cmd(m0, 1.234),
                       f"encode_torque_cmd({m0}, 1.234, x)", "decode_torque_cmd"),
        "encoder": (cp.Function.ENCODER, m0, lambda: bench.encoder(m0, 0.4321, -3.21),
                    f"encode_encoder({m0}, 0.4321, -3.21, x)", "decode_encoder"),
        "imu_gyro": (cp.Function.IMU_GYRO, imu, lambda: bench.imu_gyro(0.1, -0.2, 0.3),
                     f"encode_imu_gyro({imu}, 0.1, -0.2, 0.3, x)", "decode_imu_gyro"),
        "imu_accel": (cp.Function.IMU_ACCEL, imu, lambda: bench.imu_accel(0.1, 0.2, 9.81),
                      f"encode_imu_accel({imu}, 0.1, 0.2, 9.81, x)", "decode_imu_accel"),
        "step": (cp.Function.STEP, CFG.bench, lambda: bench.step(12345, 24_690_000),
                 f"encode_step({CFG.bench}, 12345, 24690000, x)", "decode_step"),
        "step_done": (cp.Function.STEP_DONE, CFG.controller, lambda: ctrl.step_done(12345),
                      f"encode_step_done({CFG.controller}, 12345, x)", "decode_step_done"),
    }
    for name, (function, node, make, encode, api) in makers.items():
        msgs = [make() for _ in range(16)]  # counters 0..15
        yield name, function, node, (msgs * (batch // 16 + 1))[:batch], encode, api


def _timer_cost(clock: Callable[[], int]) -> float:
    """Median cost of one clock reading [ns]."""
    gaps = []
    for _ in range(2000):
        t0 = clock()
        gaps.append(clock() - t0)
    return statistics.median(gaps)


def _measure(variants: dict[str, Callable[[], None]], rounds: int, batch: int,
             clock: Callable[[], int], overhead: float) -> dict[str, tuple[float, float]]:
    """Interleaved rounds, one batch per variant each; (p50, p99) per call [us]."""
    samples: dict[str, list[float]] = {k: [] for k in variants}
    order = list(variants.items())
    for _, run in order:  # warm up (specialisation, caches)
        run()
    for r in range(rounds):
        for key, run in order[r % len(order):] + order[:r % len(order)]:  # rotate: each
            t0 = clock()                                              # follows each
            run()
            samples[key].append((clock() - t0 - overhead) / batch / 1000.0)
    out = {}
    for key, s in samples.items():
        s.sort()
        out[key] = (s[len(s) // 2], s[min(len(s) - 1, int(0.99 * len(s)))])
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=600)
    parser.add_argument("--batch", type=int, default=64,
                        help="calls per sample (rounded to a multiple of 16)")
    parser.add_argument("--clock", choices=("thread", "wall"), default="thread")
    args = parser.parse_args(argv)
    args.batch = max(16, args.batch // 16 * 16)  # whole counter cycles: no jump between batches
    clock = time.thread_time_ns if args.clock == "thread" else time.perf_counter_ns
    overhead = _timer_cost(clock)
    db = cp.load_database()
    # (frame, ratio, its goal, our timing) per frame
    dec_ratios: list[tuple[str, float, float, tuple[float, float]]] = []
    chk_ratios: list[tuple[str, float, float, tuple[float, float]]] = []

    def emit(name: str, timing: tuple[float, float], **extra: object) -> None:
        print(json.dumps({"name": name, "p50_us": round(timing[0], 3),
                          "p99_us": round(timing[1], 3), **extra}), flush=True)

    empty = _loop("pass", "frames", frames=list(range(args.batch)))
    emit("harness_loop", _measure({"loop": empty}, args.rounds, args.batch, clock,
                                  overhead)["loop"],
         clock=args.clock, timer_overhead_ns=overhead, rounds=args.rounds, batch=args.batch,
         cantools=cantools.__version__, note="loop cost per call, included in every line")
    for name, function, node, msgs, encode, api in _cases(args.batch):
        frames = [bytes(m.data) for m in msgs]
        fid = msgs[0].arbitration_id
        msg = db.get_message_by_frame_id(fid)
        samples = [db.decode_message(fid, d, decode_choices=False) for d in frames]
        rx = cp.Receiver(CFG)
        variants = {
            "cantools": _loop("dm(fid, x)", "frames", dm=db.decode_message, fid=fid,
                              frames=frames),
            "checked": _cantools_checked(db, msg, cp.data_id(function, node), frames),
            "ours": _loop(f"dec({node}, x)", "frames", dec=cp.codecs.CODECS[function].decode,
                          frames=frames),
            "api": _loop(f"dec({node}, x)", "frames", dec=getattr(cp, api), frames=frames),
            "receiver": _loop("rd(x)", "msgs", rd=rx.decode, msgs=msgs),
            "cantools_enc": _loop("em(fid, x)", "samples", em=db.encode_message, fid=fid,
                                  samples=samples),
            "ours_enc": _loop(encode, "counters", counters=[i & 15 for i in range(args.batch)],
                              **{encode.split("(")[0]: getattr(cp, encode.split("(")[0])}),
        }
        t = _measure(variants, args.rounds, args.batch, clock, overhead)
        assert sum(rx.rejections.values()) == 0
        ratio, ratio_chk = t["cantools"][0] / t["ours"][0], t["checked"][0] / t["ours"][0]
        floor = goal(function)
        dec_ratios.append((name, ratio, floor, t["ours"]))
        chk_ratios.append((name, ratio_chk, floor, t["ours"]))
        emit(f"cantools_decode_message_{name}", t["cantools"])
        emit(f"cantools_checked_decode_{name}", t["checked"])
        emit(f"decode_{name}", t["ours"], ratio_vs_cantools=round(ratio, 2),
             ratio_vs_cantools_checked=round(ratio_chk, 2), goal=floor, met=ratio >= floor)
        emit(f"decode_api_{name}", t["api"],
             ratio_vs_cantools=round(t["cantools"][0] / t["api"][0], 2))
        emit(f"receiver_decode_{name}", t["receiver"],
             ratio_vs_cantools=round(t["cantools"][0] / t["receiver"][0], 2))
        emit(f"cantools_encode_message_{name}", t["cantools_enc"])
        emit(f"encode_{name}", t["ours_enc"],
             ratio_vs_cantools=round(t["cantools_enc"][0] / t["ours_enc"][0], 2))
    for label, ratios in (("decode_ratio_min", dec_ratios),
                          ("decode_checked_ratio_min", chk_ratios)):
        worst = min(ratios, key=lambda r: r[1] / r[2])
        emit(label, worst[3], frame=worst[0], ratio=round(worst[1], 2), goal=worst[2],
             met=all(r >= g for _, r, g, _ in ratios), clock=args.clock)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
