"""SocketCAN measurements run as one batch on a kernel with vcan (guest or native).

Run by ``conftest.py`` (:func:`hil_bench.vmcan.run_with_vcan`) as ``python
tests/vm/guest_cases.py --out RESULTS.json [CASE ...]``.

Each case measures (counts, error codes, delays) and returns plain data; the host-side
tests assert on it, so a wrong kernel behaviour fails a named host test.  Results are
written after every case, so a case that hangs costs only itself (``signal.alarm``).
"""

from __future__ import annotations

import argparse
import errno
import json
import os
import signal
import socket
import struct
import subprocess
import sys
import time
import traceback
from pathlib import Path

import batch_server
import can
import guest_runtime  # noqa: F401  (registers the runtime cases)
from guest_kit import BUDGET_S, CANDUMP_LOG, CASES, CHANNEL, bus, case, drain, percentile, sh
from guest_runtime import LockstepProcesses, realtime_processes


@case
def case_kernel() -> dict:
    """What the tests ran on: kernel release, vcan echo mode, interfaces."""
    echo = Path("/sys/module/vcan/parameters/echo")
    return {
        "release": os.uname().release,
        "vcan_echo": echo.read_text().strip() if echo.exists() else None,
        "links": sh("ip", "-brief", "link").stdout.split("\n"),
        "python_can": can.__version__,
    }


@case
def case_filters() -> dict:
    """Kernel receive filters: python-can receivers and a bare CAN_RAW socket count IDs."""
    sent_ids = [0x100, 0x105, 0x10F, 0x110, 0x200, 0x201, 0x300]
    per_id = 5
    rx_range = bus(can_filters=[{"can_id": 0x100, "can_mask": 0x7F0, "extended": False}])
    rx_exact = bus(can_filters=[{"can_id": 0x200, "can_mask": 0x7FF, "extended": False}])
    raw = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    # struct can_filter {canid_t can_id; canid_t can_mask;}: only 0x300 passes
    raw.setsockopt(socket.SOL_CAN_RAW, socket.CAN_RAW_FILTER, struct.pack("=II", 0x300, 0x7FF))
    raw.bind((CHANNEL,))
    raw.settimeout(0.3)
    tx = bus()
    for can_id in sent_ids:
        for k in range(per_id):
            tx.send(can.Message(arbitration_id=can_id, data=[k], is_extended_id=False))
    out = {
        "sent_ids": sent_ids,
        "per_id": per_id,
        "kernel_filtered": [rx_range._is_filtered, rx_exact._is_filtered],
    }
    for name, rx in (("range_0x100_mask_0x7F0", rx_range), ("exact_0x200", rx_exact)):
        counts: dict[str, int] = {}
        for msg in drain(rx):
            counts[hex(msg.arbitration_id)] = counts.get(hex(msg.arbitration_id), 0) + 1
        out[name] = counts
    raw_counts: dict[str, int] = {}
    while True:
        try:
            frame = raw.recv(16)
        except TimeoutError:
            break
        can_id = struct.unpack_from("=I", frame)[0] & socket.CAN_SFF_MASK
        raw_counts[hex(can_id)] = raw_counts.get(hex(can_id), 0) + 1
    out["raw_socket_exact_0x300"] = raw_counts
    for b in (rx_range, rx_exact, tx):
        b.shutdown()
    raw.close()
    return out


@case
def case_bcm_periodic() -> dict:
    """``send_periodic`` through the kernel's broadcast manager: rate, update, stop."""
    period = 0.01
    rx = bus(can_filters=[{"can_id": 0x700, "can_mask": 0x7FF, "extended": False}])
    tx = bus()
    task = tx.send_periodic(can.Message(arbitration_id=0x700, data=[1], is_extended_id=False),
                            period)
    stamps: list[float] = []
    first_data: set[int] = set()
    end = time.monotonic() + 1.0
    while time.monotonic() < end:
        msg = rx.recv(timeout=0.1)
        if msg is not None:
            stamps.append(msg.timestamp)
            first_data.add(msg.data[0])
    drain(rx, quiet_s=0.0, limit_s=0.05)
    task.modify_data(can.Message(arbitration_id=0x700, data=[2], is_extended_id=False))
    time.sleep(0.1)
    # frames already queued in the socket before the update may still read 1
    after_modify = [m.data[0] for m in drain(rx, quiet_s=0.05, limit_s=0.3)]
    # The kernel goes on sending while this process does nothing at all: what the
    # broadcast manager is for, and why it must not carry a liveness heartbeat.
    drain(rx, quiet_s=0.05, limit_s=0.2)
    time.sleep(0.3)
    while_idle = len(drain(rx, quiet_s=0.05, limit_s=1.0))
    task.stop()
    drain(rx, quiet_s=0.05, limit_s=0.5)
    time.sleep(0.2)
    after_stop = len(drain(rx, quiet_s=0.1, limit_s=0.5))
    # A second task, then the owning socket closes: the kernel drops its tasks.
    task2 = tx.send_periodic(can.Message(arbitration_id=0x700, data=[3], is_extended_id=False),
                             period)
    time.sleep(0.1)
    tx.shutdown()
    del task2
    drain(rx, quiet_s=0.05, limit_s=0.5)
    time.sleep(0.2)
    after_close = len(drain(rx, quiet_s=0.1, limit_s=0.5))
    rx.shutdown()
    intervals = [b - a for a, b in zip(stamps, stamps[1:], strict=False)]
    return {
        "task_class": f"{type(task).__module__}.{type(task).__name__}",
        "period_s": period,
        "count_1s": len(stamps),
        "interval_p50_s": percentile(intervals, 50),
        "interval_p99_s": percentile(intervals, 99),
        "data_before": sorted(first_data),
        "data_after_modify": after_modify,
        "frames_while_process_idle_0p3s_drained": while_idle,
        "frames_after_stop": after_stop,
        "frames_after_socket_close": after_close,
    }


@case
def case_enobufs() -> dict:
    """A token-bucket qdisc on vcan0 makes sends fail with ENOBUFS; count, no crash."""
    # 10 kbit/s drains under 80 frames/s, far below what even a slow guest sends, so
    # the queue fills whatever the host's load
    add = sh("tc", "qdisc", "add", "dev", CHANNEL, "root", "tbf",
             "rate", "10kbit", "burst", "1600", "limit", "3000")
    tx = bus()
    sent = 0
    codes: dict[str, int] = {}
    messages: set[str] = set()
    attempts = 3000
    for k in range(attempts):
        try:
            tx.send(can.Message(arbitration_id=0x123, data=k.to_bytes(4, "little"),
                                is_extended_id=False))
            sent += 1
        except can.CanOperationError as exc:
            code = errno.errorcode.get(exc.error_code or 0, str(exc.error_code))
            codes[code] = codes.get(code, 0) + 1
            messages.add(str(exc).split(" [Error Code")[0])
    # The bare syscall: a non-blocking CAN_RAW send into the full qdisc.
    raw = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    raw.bind((CHANNEL,))
    raw_codes: dict[str, int] = {}
    frame = struct.pack("=IB3x8s", 0x125, 8, bytes(8))
    for _ in range(attempts):
        try:
            raw.send(frame, socket.MSG_DONTWAIT)
        except OSError as exc:
            name = errno.errorcode.get(exc.errno or 0, str(exc.errno))
            raw_codes[name] = raw_codes.get(name, 0) + 1
    raw.close()
    sh("tc", "qdisc", "del", "dev", CHANNEL, "root")
    time.sleep(0.1)
    recovered = True
    try:
        tx.send(can.Message(arbitration_id=0x124, data=[1], is_extended_id=False))
    except can.CanError:
        recovered = False
    tx.shutdown()
    return {
        "qdisc_add_rc": add.returncode,
        "qdisc_add_err": add.stderr.strip(),
        "attempts": attempts,
        "sent": sent,
        "errors": codes,
        "messages": sorted(messages),
        "raw_nonblocking_errors": raw_codes,
        "send_ok_after_qdisc_removed": recovered,
    }


@case
def case_netem_delay() -> dict:
    """netem on vcan0 delays frames between sockets of this host (needs vcan echo=1)."""
    rx = bus(can_filters=[{"can_id": 0x321, "can_mask": 0x7FF, "extended": False}])
    tx = bus()

    def latencies(n: int) -> list[float]:
        out = []
        for k in range(n):
            t0 = time.monotonic()
            tx.send(can.Message(arbitration_id=0x321, data=[k & 0xFF], is_extended_id=False))
            msg = rx.recv(timeout=1.0)
            if msg is not None:
                out.append(time.monotonic() - t0)
        return out

    base = latencies(20)
    add = sh("tc", "qdisc", "add", "dev", CHANNEL, "root", "netem", "delay", "20ms")
    delayed = latencies(20)
    sh("tc", "qdisc", "del", "dev", CHANNEL, "root")
    tx.shutdown()
    rx.shutdown()
    return {
        "qdisc_add_rc": add.returncode,
        "qdisc_add_err": add.stderr.strip(),
        "base_p50_s": percentile(base, 50),
        "delayed_p50_s": percentile(delayed, 50),
        "delayed_min_s": min(delayed) if delayed else None,
        "received": [len(base), len(delayed)],
    }


@case
def case_link_down() -> dict:
    """``ip link set vcan0 down`` under an open bus: send errors, then recovery on up."""
    tx = bus()
    rx = bus(can_filters=[{"can_id": 0x555, "can_mask": 0x7FF, "extended": False}])
    tx.send(can.Message(arbitration_id=0x555, data=[0], is_extended_id=False))
    before = rx.recv(timeout=1.0) is not None
    down = sh("ip", "link", "set", "dev", CHANNEL, "down")
    down_error = None
    try:
        tx.send(can.Message(arbitration_id=0x555, data=[1], is_extended_id=False))
    except can.CanOperationError as exc:
        down_error = errno.errorcode.get(exc.error_code or 0, str(exc.error_code))
    recv_error = None
    try:
        rx.recv(timeout=0.2)
    except can.CanError as exc:
        recv_error = type(exc).__name__ + ": " + str(exc)
    up = sh("ip", "link", "set", "dev", CHANNEL, "up")
    time.sleep(0.05)
    drain(rx, quiet_s=0.05, limit_s=0.2)
    after_error = None
    try:
        tx.send(can.Message(arbitration_id=0x555, data=[2], is_extended_id=False))
    except can.CanOperationError as exc:
        after_error = str(exc)
    after = rx.recv(timeout=1.0)
    tx.shutdown()
    rx.shutdown()
    return {
        "ip_down_rc": down.returncode,
        "ip_up_rc": up.returncode,
        "received_before": before,
        "send_error_while_down": down_error,
        "recv_error_while_down": recv_error,
        "send_error_after_up": after_error,
        "received_after_up": None if after is None else list(after.data),
    }


DBC = Path(__file__).resolve().parents[2] / "can_protocol" / "sphere.dbc"


def _dbc_frames(rounds: int) -> list[can.Message]:
    """Every message of the project's DBC, ``rounds`` times, alive counter stepping."""
    import cantools  # only this case needs it; it costs seconds to import under TCG

    db = cantools.database.load_file(DBC)
    frames = []
    for k in range(rounds):
        for m in db.messages:
            values = {}
            for sig in m.signals:
                lo = 0 if sig.minimum is None else sig.minimum
                hi = lo if sig.maximum is None else sig.maximum
                values[sig.name] = min(max(0, lo), hi)
                if sig.name == "E2E_Counter":
                    values[sig.name] = k % (int(hi) + 1)
            frames.append(can.Message(arbitration_id=m.frame_id, data=m.encode(values),
                                      is_extended_id=m.is_extended_frame))
    return frames


@case
def case_candump_log() -> dict:
    """``candump -L`` beside the sender records every frame; the host decodes the log.

    Nothing here waits a fixed time (the guest runs under software emulation on a shared
    host): the frames go out once candump's socket is in the kernel's receive list, and
    ``-n`` makes candump exit after exactly that many frames, so none is lost in its
    socket queue at a signal."""
    out_dir = Path(os.environ.get("VMCAN_OUT", "/tmp"))
    log_path = out_dir / "candump_session.log"
    frames = _dbc_frames(rounds=3)
    before = _receivers(CHANNEL)
    with open(log_path, "w") as sink:
        dump = subprocess.Popen([*CANDUMP_LOG, "-n", str(len(frames)), CHANNEL], stdout=sink)
        bound = _wait_for_receiver(CHANNEL, before, dump)
        tx = bus()
        for msg in frames:
            tx.send(msg)
        try:
            rc = dump.wait(timeout=30)
        except subprocess.TimeoutExpired:
            dump.send_signal(signal.SIGINT)
            rc = dump.wait(timeout=5)
        tx.shutdown()
    return {
        "log": str(log_path),
        "candump_rc": rc,
        "candump_bound": bound,
        "sent": [[m.arbitration_id, m.data.hex()] for m in frames],
    }


def _receivers(channel: str) -> int:
    """Receive-list entries of ``channel`` in /proc/net/can/rcvlist_all (-1 if absent)."""
    try:
        text = Path("/proc/net/can/rcvlist_all").read_text()
    except OSError:
        return -1
    return sum(1 for line in text.splitlines() if line.split()[:1] == [channel])


def _wait_for_receiver(channel: str, before: int, proc: subprocess.Popen,
                       limit_s: float = 20.0) -> bool:
    """Wait until a new receiver of ``channel`` is registered (candump has bound)."""
    end = time.monotonic() + limit_s
    while time.monotonic() < end and proc.poll() is None:
        now = _receivers(channel)
        if now < 0:          # no proc listing in this kernel: fall back to a generous wait
            time.sleep(2.0)
            return False
        if now > before:
            return True
        time.sleep(0.02)
    return False


def _alarm(_signum, _frame):
    raise TimeoutError("case exceeded its time budget")


#: The process pairs that run one after the other, each on what is left of the batch's
#: budget (``$VMCAN_BATCH_BUDGET_S``), after the kernel and runtime cases: four
#: interpreters at once under TCG would slow every pair down.
SEQUENTIAL = ("lockstep_odrive", "lockstep_moteus", "lockstep_cubemars", "realtime_processes")
#: each sequential case's own wall-time cap (s), on top of the batch's budget: a case that
#: hangs (a real-time emulator that is never released) must leave the others their time
#: and the batch its results. Seen: ODrive 141-226 s quiet, 428 s at load 4.5; moteus 202 s;
#: the real-time controller alone took 240 s to bind its socket at load 6-7.
#: A case without a cap here (the CubeMars pair) has what is left of the batch's budget.
SEQUENTIAL_CAP_S = {"lockstep_odrive": 660.0, "lockstep_moteus": 660.0,
                    "realtime_processes": 480.0}
#: drive profile -> (scenario variable, interface): moteus speaks CAN FD on an FD-MTU vcan
PAIRS = {"lockstep_odrive": ("VMCAN_ODRIVE_SCENARIO", "vcan2"),
         "lockstep_moteus": ("VMCAN_MOTEUS_SCENARIO", "vcan3"),
         "lockstep_cubemars": ("VMCAN_CUBEMARS_SCENARIO", "vcan2")}


def _sequential(name: str, remaining_s: float) -> dict:
    if name == "realtime_processes":
        return realtime_processes(remaining_s)
    variable, channel = PAIRS[name]
    pair = LockstepProcesses(os.environ[variable], channel=channel,
                             prefix=name.removeprefix("lockstep_") + "_")
    pair.start()
    return pair.collect(remaining_s)


#: the cases that start controller and emulator processes
PROCESS_CASES = ("lockstep_processes", *SEQUENTIAL)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", required=True, type=Path)
    kernel_first = sorted(CASES, key=lambda c: c.startswith("runtime_"))  # stable sort
    parser.add_argument("cases", nargs="*", default=[*kernel_first, "lockstep_processes",
                                                     *SEQUENTIAL])
    args = parser.parse_args(argv)
    # this process needs the fork server's stack for its own runtime cases: it imports it
    # first and the server inherits it (two imports side by side take each other's CPU)
    shares = any(c in CASES and c.startswith("runtime_") for c in args.cases)
    server = batch_server.start(args.cases, PROCESS_CASES, shares)
    try:
        return _run_cases(args)
    finally:
        batch_server.stop(server)


def _run_cases(args: argparse.Namespace) -> int:
    results: dict[str, dict] = {}
    signal.signal(signal.SIGALRM, _alarm)
    t_batch = time.monotonic()
    budget = float(os.environ.get("VMCAN_BATCH_BUDGET_S", "840"))
    pair = None
    if "lockstep_processes" in args.cases:
        pair = LockstepProcesses()
        pair.start()
    for name in [c for c in args.cases if c in CASES]:
        start = time.monotonic()
        signal.alarm(BUDGET_S[name])
        try:
            results[name] = {"ok": True, "data": CASES[name]()}
        except Exception:  # noqa: BLE001 - every failure is reported to the host test
            results[name] = {"ok": False, "error": traceback.format_exc()}
        finally:
            signal.alarm(0)
        results[name]["seconds"] = round(time.monotonic() - start, 3)
        args.out.write_text(json.dumps(results, indent=1, default=str))
        print(f"case {name}: {'ok' if results[name]['ok'] else 'ERROR'} "
              f"{results[name]['seconds']} s", flush=True)
    if pair is not None:
        start = time.monotonic()
        try:
            results["lockstep_processes"] = {"ok": True, "data": pair.collect(
                max(30.0, budget - (start - t_batch)))}
        except Exception:  # noqa: BLE001
            results["lockstep_processes"] = {"ok": False, "error": traceback.format_exc()}
        results["lockstep_processes"]["seconds"] = round(time.monotonic() - start, 3)
        args.out.write_text(json.dumps(results, indent=1, default=str))
        print(f"case lockstep_processes: waited {results['lockstep_processes']['seconds']} s",
              flush=True)
    # collected before the host's guest timeout, so the other results survive
    for name in [c for c in SEQUENTIAL if c in args.cases]:
        start = time.monotonic()
        try:
            left = max(30.0, budget - (start - t_batch))
            results[name] = {"ok": True, "data": _sequential(
                name, min(left, SEQUENTIAL_CAP_S.get(name, left)))}
        except Exception:  # noqa: BLE001
            results[name] = {"ok": False, "error": traceback.format_exc()}
        results[name]["seconds"] = round(time.monotonic() - start, 3)
        args.out.write_text(json.dumps(results, indent=1, default=str))
        print(f"case {name}: {'ok' if results[name]['ok'] else 'ERROR'} "
              f"{results[name]['seconds']} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
