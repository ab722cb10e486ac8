"""The real-time pair as a user runs it: emulator, controller and (optionally) the
operator's console as three processes on one bus (shared by ``bench_monitor.py``).

The bus is python-can's ``udp_multicast`` (``firmware_py.runtime.udpbus``: a multicast
group on this host's loopback, one port per run so that runs never hear each other),
which works across processes where there is no vcan. The processes are the installed
command lines: ``hil-bench emulate --realtime``, ``firmware-py run --realtime --record``
and ``firmware-py monitor`` in a real terminal (tmux), the console decoding the bus for
the whole run (its frame count read from its screen). What is compared is the
controller's own trace: its frames per function, the torque frames' intervals, the
overruns and loop timing its status frames carried, and the state it ended in.
"""

from __future__ import annotations

import collections
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import can
import numpy as np

import can_protocol as cp
from can_protocol.codecs import decode_payload
from can_protocol.ids import split_frame_id

_BIN = Path(sys.executable).parent
_TICKS = os.sysconf("SC_CLK_TCK")
GROUP = "239.74.163.2"


def cpu_s(pid: int) -> float:
    """utime + stime of a process [s] (all its threads)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / _TICKS


def nice_of(pid: int) -> int:
    """A process's nice value (its main thread's, /proc/PID/stat)."""
    return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[16])


def tmux(*args: str, server: str | None = None, check: bool = False) -> str:
    """Run a tmux command (on the private server ``server`` if given: another user's
    server may impose its own window size); its stdout."""
    cmd = ["tmux"] + (["-L", server] if server else []) + list(args)
    # a terminal type tmux knows (under pytest TERM may be unset or "dumb")
    env = {**os.environ, "TERM": "xterm-256color"}
    return subprocess.run(cmd, capture_output=True, text=True, check=check, env=env).stdout


def pane_process(session: str, name: str = "monitor", server: str | None = None) -> int:
    """The pid of the program of a tmux session's pane (the shell may exec or fork it)."""
    pid = int(tmux("display", "-p", "-t", session, "#{pane_pid}", server=server, check=True))
    for _ in range(50):
        if name.encode() in Path(f"/proc/{pid}/cmdline").read_bytes():
            return pid
        kids = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
        if kids:
            pid = int(kids[0])
        else:
            time.sleep(0.1)
    raise RuntimeError(f"{name} process not found in {session}")


def frames_on_screen(session: str, server: str | None = None) -> int | None:
    """The console's "frames N" as its screen shows it (``tmux capture-pane``)."""
    screen = tmux("capture-pane", "-p", "-t", session, server=server)
    m = re.search(r"frames (\d+)", screen)
    return int(m.group(1)) if m else None


def udp_multicast_available() -> bool:
    """Two buses of one group exchange a frame (a host without multicast routes fails)."""
    from firmware_py.runtime.bus import make_bus
    channel = f"{GROUP}:{random.randint(44000, 44999)}"
    try:
        with make_bus("udp_multicast", channel) as a, make_bus("udp_multicast", channel) as b:
            a.send(can.Message(arbitration_id=0x7F0, data=b"\x01", is_extended_id=False))
            return b.recv(timeout=1.0) is not None
    except (can.CanError, OSError, RuntimeError):
        return False


def controller_figures(trace: Path) -> dict:
    """What the controller sent (its ``--record`` trace, frames marked sent) and what its
    status frames said."""
    cfg = cp.BusConfig()
    per_function: collections.Counter[str] = collections.Counter()
    torque: list[float] = []
    statuses: list[tuple[float, object]] = []
    timings: list[object] = []
    received = 0
    last_rx = None
    torque_id = cp.frame_id(cfg, cp.Function.TORQUE_CMD, cfg.motors[0])
    for m in can.LogReader(str(trace)):
        if m.is_rx:
            received += 1
            last_rx = m.timestamp
            continue
        split = split_frame_id(cfg, m.arbitration_id)
        if split is None:
            per_function[hex(m.arbitration_id)] += 1
            continue
        fn, node = split
        per_function[fn.name] += 1
        if m.arbitration_id == torque_id:
            torque.append(m.timestamp)
        elif fn is cp.Function.CONTROLLER_STATUS:
            statuses.append((m.timestamp, decode_payload(fn, node, bytes(m.data))))
        elif fn is cp.Function.CONTROLLER_TIMING:
            timings.append(decode_payload(fn, node, bytes(m.data)))
    dt = np.diff(np.array(torque)) * 1e3
    out: dict = {"sent_per_function": dict(sorted(per_function.items())),
                 "received": received}
    if len(dt):
        span = torque[-1] - torque[0]
        out |= {"torque_frames_per_s": (len(torque) - 1) / span if span > 0 else None,
                "torque_interval_ms_p50": float(np.percentile(dt, 50)),
                "torque_interval_ms_p99": float(np.percentile(dt, 99)),
                "torque_interval_ms_max": float(dt.max())}
    if statuses:
        states = [s.state.name for _, s in statuses]
        overruns = sum((b.overruns - a.overruns) % 65536
                       for (_, a), (_, b) in zip(statuses, statuses[1:], strict=False))
        span = statuses[-1][0] - statuses[0][0]
        out |= {"final_state": states[-1], "final_fault": statuses[-1][1].fault_reason.name,
                "ran": "RUNNING" in states,
                "running_at_end": states[-1] == "RUNNING",
                # a fault first reported after the last frame the controller received is
                # the end of the run (the emulator stopped first), not a fault while driven
                "fault_after_last_rx_s": next(
                    (round(t - last_rx, 3) for t, s in statuses
                     if s.state.name == "FAULT" and last_rx is not None), None),
                "overruns": overruns,
                "overruns_per_s": overruns / span if span > 0 else None}
    if timings:
        jit = np.array([t.jitter_max_us for t in timings])
        comp = np.array([t.compute_p99_us for t in timings])
        out |= {"status_jitter_max_us_p50": float(np.median(jit)),
                "status_jitter_max_us_max": int(jit.max()),
                "status_compute_p99_us_p50": float(np.median(comp)),
                "status_saturated_jitter_reports": int((jit >= 8191).sum()),
                "status_reports": len(timings)}
    return out


def _stop(proc: subprocess.Popen, wait_s: float = 20.0) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=wait_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def pair_run(config: Path, seconds: float, monitor: bool, workdir: Path, *,
             refresh_s: float = 0.25, emulator_prefix: tuple[str, ...] = ()) -> dict:
    """One run of the three (two) processes; the controller runs ``seconds`` of loop.
    ``emulator_prefix``: a command the emulator runs under (e.g. ``chrt -f 70``: it stands
    for the robot's sensors, which on a robot do not share the computer's CPU)."""
    port = random.randint(43200, 43999)
    channel = f"{GROUP}:{port}"
    bus = ["--interface", "udp_multicast", "--channel", channel]
    tag = uuid.uuid4().hex[:8]
    trace = workdir / f"ctl-{tag}.log"
    session = f"rtmon-{tag}"
    row: dict = {"monitor": monitor, "channel": channel, "seconds": seconds}
    console_pid = None
    socket = ""
    if monitor:
        tmux("new-session", "-d", "-s", session, "-x", "160", "-y", "60",
             f"exec {_BIN / 'firmware-py'} monitor {' '.join(bus)} --refresh {refresh_s}",
             server=session, check=True)
        console_pid = pane_process(session, server=session)
        socket = tmux("display", "-p", "#{socket_path}", server=session).strip()
    emu_log = open(workdir / f"emu-{tag}.txt", "w")  # noqa: SIM115 - closed below
    ctl_log = workdir / f"ctl-{tag}.txt"
    emu = subprocess.Popen([*emulator_prefix, str(_BIN / "hil-bench"), "-v", "emulate",
                            "--config",
                            str(config), "--realtime", *bus, "--duration",
                            str(seconds + 60.0), "--startup-timeout", str(seconds + 60.0)],
                           stdout=emu_log, stderr=subprocess.STDOUT)
    try:
        c0 = cpu_s(console_pid) if console_pid else None
        w0 = time.monotonic()
        with open(ctl_log, "w") as out:
            ctl = subprocess.run([str(_BIN / "firmware-py"), "-v", "run", "--config",
                                  str(config), "--realtime", *bus, "--duration",
                                  str(seconds), "--record", str(trace)],
                                 stdout=out, stderr=subprocess.STDOUT,
                                 timeout=seconds + 300.0)
        w1 = time.monotonic()
        row["controller_rc"] = ctl.returncode
        if console_pid:
            row["console_frames"] = frames_on_screen(session, server=session)
            if row["console_frames"] is None:       # what the terminal showed instead
                row["console_screen"] = tmux("capture-pane", "-p", "-t", session,
                                             server=session).strip()[:800]
            row["console_cpu_share"] = (cpu_s(console_pid) - c0) / (w1 - w0)
            row["console_nice"] = nice_of(console_pid)
    finally:
        _stop(emu)
        emu_log.close()
        if monitor:
            tmux("kill-server", server=session)
            if socket:
                Path(socket).unlink(missing_ok=True)
    text = ctl_log.read_text()
    m = re.search(r"recording: (\d+) own frames written past the bound.*?, (\d+) written out "
                  r"of order, stamp-to-queue lag up to ([\d.]+) ms", text)
    if m:
        row["recording_forced"], row["recording_out_of_order"] = int(m[1]), int(m[2])
        row["recording_lag_ms"] = float(m[3])
    m = re.search(r"\(hardening: ([^)]*)\)", text)
    row["controller_hardening"] = m[1] if m else None
    row["controller_faults"] = re.findall(r"fault: (\S+) \(state (\w+)\)", text)
    said = (workdir / f"emu-{tag}.txt").read_text()
    m = re.search(r"operator: (controller RUNNING|controller not seen RUNNING \((\w+))"
                  r".*?after (\d+) arm", said)
    if m:
        row["arm_outcome"] = "running" if m[1] == "controller RUNNING" else m[2]
        row["arm_commands"] = int(m[3])
    row |= controller_figures(trace)
    # the status frames come at 10 Hz: a controller that ran for less than a period
    # before it faulted is seen running in its log only
    row["armed"] = bool(row.get("ran")) or any(st == "running"
                                               for _, st in row["controller_faults"])
    row["trace_frames"] = row["received"] + sum(row["sent_per_function"].values())
    return row


def have_tmux() -> bool:
    return shutil.which("tmux") is not None
