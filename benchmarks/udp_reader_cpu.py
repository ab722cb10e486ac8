"""The CPU share of a bare python-can ``udp_multicast`` reader at a given frame rate: what
the bus itself costs a process that listens to it (the console's share on that bus
includes it; a SocketCAN read does not pay it).

One process sends 8-byte classic frames at ``RATE`` frames/s for ``--seconds``, another
only calls ``bus.recv``; prints one JSON line (frames, rate, the reader's CPU time over
its wall time). Usage: ``python benchmarks/udp_reader_cpu.py [--rate 3000] [--seconds 10]``.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import random
import time

import can

GROUP = "239.74.163.2"


def _sender(port: int, rate: float, seconds: float, ready) -> None:
    bus = can.Bus(interface="udp_multicast", channel=GROUP, port=port)
    ready.wait()
    msg = can.Message(arbitration_id=0x101, data=bytes(8), is_extended_id=False)
    t0, n = time.perf_counter(), 0
    while (now := time.perf_counter() - t0) < seconds:
        while n < int(now * rate):
            bus.send(msg)
            n += 1
        time.sleep(0.0005)
    bus.shutdown()


def _reader(port: int, ready, out) -> None:
    bus = can.Bus(interface="udp_multicast", channel=GROUP, port=port)
    ready.set()
    n, cpu0, wall0 = 0, time.process_time(), time.perf_counter()
    last = wall0
    while bus.recv(timeout=1.0) is not None:
        n += 1
        last = time.perf_counter()
    out.put((n, (time.process_time() - cpu0) / max(last - wall0, 1e-9)))
    bus.shutdown()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate", type=float, default=3000.0, help="frames per second")
    ap.add_argument("--seconds", type=float, default=10.0)
    args = ap.parse_args()
    port = random.randint(44000, 44999)
    ready, out = mp.Event(), mp.Queue()
    reader = mp.Process(target=_reader, args=(port, ready, out))
    sender = mp.Process(target=_sender, args=(port, args.rate, args.seconds, ready))
    reader.start()
    sender.start()
    sender.join()
    reader.join()
    n, share = out.get()
    print(json.dumps({"name": "udp_reader_cpu", "frames": n, "rate": args.rate,
                      "reader_cpu_share": round(share, 3)}), flush=True)


if __name__ == "__main__":
    main()
