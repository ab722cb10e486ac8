"""Cost of authentication per frame (JSON lines): MAC generation and verification, the
classic-CAN stream authenticator, the separate cryptographic PDU and the sync.

Lines (``us_p50``/``us_p99`` per frame, thread CPU time):

* ``cmac_floor``: one AES-128-CMAC of 20 bytes (``MacEngine.tag``: copy of the prepared
  context, update, finalize), what every line below pays at least once.
* ``secure_inframe_classic`` / ``verify_inframe_classic``: ArmCmd (2 bytes) with an
  8-bit FV and a 24-bit MAC (``TxStream.secure``, ``RxStream.verify``: FV
  reconstruction, CMAC, compare, accept).
* ``secure_inframe_fd`` / ``verify_inframe_fd``: ImuGyro (8 bytes) with an 8-bit FV and
  a 64-bit MAC, padded to 20 bytes.
* ``verify_bad_mac_classic``: a forged ArmCmd with the next FV bits and a wrong MAC (two
  CMACs: at the FV and, for the replay test, one wrap below): the cost of a flood.
* ``window_observe``: one covered frame at a receiver (append, PENDING);
  ``window_check_per_frame``: a whole window at the receiver (every covered frame
  observed, then the authenticator checked) divided by its frames (the IMU's window:
  gyro and accel for 6 periods and one magnetometer frame, 13 frames), the scheme's
  whole cost per frame; ``window_cover`` / ``window_authenticator_per_frame``: the same
  at the sender.
* ``separate_release``: a held Setpoint verified by its cryptographic PDU.
* ``sync_verify``: one freshness sync.

Method: each sample is a batch of ``--batch`` operations; the variants run interleaved
for ``--rounds`` rounds; p50/p99 over the batches, per operation.

Run: ``nice -n 5 python benchmarks/bench_secoc.py [--rounds 200] [--batch 64]``
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from can_protocol.secoc import (
    HeldPdu,
    MacEngine,
    RxStream,
    TxStream,
    WindowReceiver,
    WindowSender,
    build_sync,
    generate_key_file,
    verify_sync,
)

GYRO, ACCEL, MAG, AUTH = 0x104, 0x144, 0x184, 0x3C4


def _engine() -> MacEngine:
    with tempfile.TemporaryDirectory() as folder:
        return MacEngine(generate_key_file(Path(folder) / "bench.key").current)


def _cases(engine: MacEngine, batch: int) -> dict[str, tuple[Callable[[], None], int]]:
    """name -> (one batch, operations per batch)."""
    arm = bytes((0x5A, 0x11))
    gyro = bytes(range(8))

    def secure_classic():
        tx = TxStream(0x81, 24, 8)
        tx.freshness.start_trip(1)
        for _ in range(batch):
            tx.secure(engine, arm)

    tx_c = TxStream(0x81, 24, 8)
    tx_c.freshness.start_trip(1)
    frames_c = [tx_c.secure(engine, arm) for _ in range(batch)]

    def verify_classic():
        rx = RxStream(0x81, 2, 24, 8)
        rx.freshness.start_trip(1)
        for data in frames_c:
            rx.verify(engine, data)

    def secure_fd():
        tx = TxStream(GYRO, 64, 8, fd=True)
        tx.freshness.start_trip(1)
        for _ in range(batch):
            tx.secure(engine, gyro)

    tx_f = TxStream(GYRO, 64, 8, fd=True)
    tx_f.freshness.start_trip(1)
    frames_f = [tx_f.secure(engine, gyro) for _ in range(batch)]

    def verify_fd():
        rx = RxStream(GYRO, 8, 64, 8, fd=True)
        rx.freshness.start_trip(1)
        for data in frames_f:
            rx.verify(engine, data)

    forged = [bytes(f[:2]) + bytes(4) for f in frames_c]  # the next FV, a wrong MAC

    def verify_bad():
        rx = RxStream(0x81, 2, 24, 8)
        rx.freshness.start_trip(1)
        for data in forged:
            rx.verify(engine, data)

    periods = 6
    window_frames = [(GYRO, gyro), (ACCEL, gyro)] * periods + [(MAG, gyro)]
    wtx = WindowSender(AUTH, (GYRO, ACCEL, MAG))
    wtx.start_trip(1)
    windows = []
    for _ in range(batch):
        for f in window_frames:
            wtx.cover(*f)
        windows.append(wtx.authenticator(engine))

    def observe():
        rx = WindowReceiver(AUTH, (GYRO, ACCEL, MAG), max_frames=batch + 1)
        rx.start_trip(1)
        for _ in range(batch):
            rx.observe(GYRO, gyro)

    def check():
        rx = WindowReceiver(AUTH, (GYRO, ACCEL, MAG), max_frames=len(window_frames))
        rx.start_trip(1)
        for auth in windows:
            for f in window_frames:
                rx.observe(*f)
            rx.check(engine, auth)

    def cover():
        tx = WindowSender(AUTH, (GYRO, ACCEL, MAG))
        tx.start_trip(1)
        for _ in range(batch):
            tx.cover(GYRO, gyro)

    def authenticate():
        tx = WindowSender(AUTH, (GYRO, ACCEL, MAG))
        tx.start_trip(1)
        for _ in range(batch):
            for f in window_frames:
                tx.cover(*f)
            tx.authenticator(engine)

    setpoint = bytes(range(6))
    tx_s = TxStream(0x341, 24, 8)
    tx_s.freshness.start_trip(1)
    cryptos = [bytes((13,)) + tx_s.trailer(engine, setpoint) for _ in range(batch)]

    def release():
        held = HeldPdu(RxStream(0x341, 6, 24, 8), link=13)
        held.stream.freshness.start_trip(1)
        for crypto in cryptos:
            held.hold(setpoint)
            held.release(engine, crypto)

    syncs = [build_sync(engine, 4, t + 1) for t in range(batch)]
    engines = {engine.key_id: engine}

    def sync():
        for data in syncs:
            verify_sync(engines, 4, data, 0)

    message = bytes(20)  # data ID, an 8-byte payload, the FV: what one frame's MAC covers

    def floor():
        for _ in range(batch):
            engine.tag(message)

    n = len(window_frames)
    # window_check and window_authenticator include observe/cover of every covered frame;
    # per frame they are the whole receiver (or sender) cost of the scheme
    return {
        "cmac_floor": (floor, batch),
        "secure_inframe_classic": (secure_classic, batch),
        "verify_inframe_classic": (verify_classic, batch),
        "secure_inframe_fd": (secure_fd, batch),
        "verify_inframe_fd": (verify_fd, batch),
        "verify_bad_mac_classic": (verify_bad, batch),
        "window_observe": (observe, batch),
        "window_check_per_frame": (check, batch * n),
        "window_cover": (cover, batch),
        "window_authenticator_per_frame": (authenticate, batch * n),
        "separate_release": (release, batch),
        "sync_verify": (sync, batch),
    }


def main(argv: list[str] | None = None) -> None:
    """Print one JSON line per case (see the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=200)
    parser.add_argument("--batch", type=int, default=64)
    args = parser.parse_args(argv)
    engine = _engine()
    cases = _cases(engine, args.batch)
    samples: dict[str, list[float]] = {name: [] for name in cases}
    names = list(cases)
    clock = time.thread_time_ns
    for r in range(args.rounds):
        for name in names[r % len(names):] + names[:r % len(names)]:
            run, ops = cases[name]
            t0 = clock()
            run()
            samples[name].append((clock() - t0) / ops / 1e3)
    for name, values in samples.items():
        values.sort()
        print(json.dumps({"name": name, "us_p50": round(statistics.median(values), 3),
                          "us_p99": round(values[int(0.99 * (len(values) - 1))], 3),
                          "rounds": args.rounds, "batch": args.batch, "pid": os.getpid()}))


if __name__ == "__main__":
    main()
