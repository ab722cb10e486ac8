"""In-guest cases of the runtime over real SocketCAN: the fault policy with both cores
in one process (``runtime_pair.py``), and the two console scripts as separate processes.
"""

from __future__ import annotations

import os
import signal
import socket
import struct
import subprocess
import threading
import time
from pathlib import Path

from forkserver import spawn
from guest_kit import CANDUMP_LOG, CHANNEL, bus, case, sh

# -- the runtime's fault policy on real SocketCAN ------------------------------------------

def _pair():
    from runtime_pair import Pair  # imports the controller and emulator stacks (slow in TCG)

    return Pair(bus(), bus())


def _fault_and_rearm(inject, clear, limit: int = 400) -> dict:
    """Run to torque, inject a fault, check zero torque after it, clear, disarm + arm."""
    from runtime_pair import torque_nonzero

    import can_protocol as cp

    pair = _pair()
    first = pair.run_until(torque_nonzero, 100)
    for _ in range(10):
        pair.step()
    faulted = inject(pair, limit)
    clear()
    after = [pair.step() for _ in range(15)]
    pair.operator(cp.ArmCommand.DISARM)
    pair.step()
    pair.operator(cp.ArmCommand.ARM)
    rearmed = pair.run_until(torque_nonzero, 100)
    pair.ctl_bus.shutdown()
    pair.emu_bus.shutdown()
    return {
        "first_torque_step": None if first is None else first["k"],
        "fault_step": None if faulted is None else faulted["k"],
        "fault_reason": None if faulted is None else faulted["fault"],
        "states_after": sorted({r["state"] for r in after}),
        "torques_after": sorted({t for r in after for t in r["torque_nm"]}),
        "served_after": all(r["served"] for r in after),
        "rearmed_step": None if rearmed is None else rearmed["k"],
        "rearmed_state": None if rearmed is None else rearmed["state"],
        "steps": pair.k,
        "recv_errors": pair.recv_errors,
    }


@case(budget_s=480)
def case_runtime_filtered_pair() -> dict:
    """Each side on a bus with kernel filters for its own frames only: counted per ID."""
    from runtime_pair import Pair, receive_filters, torque_nonzero

    import can_protocol as cp

    filters = receive_filters(cp.BusConfig())
    pair = Pair(bus(can_filters=filters["controller"]), bus(can_filters=filters["emulator"]))
    first = pair.run_until(torque_nonzero, 100)
    for _ in range(40):
        pair.step()
    pair.ctl_bus.shutdown()
    pair.emu_bus.shutdown()
    return {
        "first_torque_step": None if first is None else first["k"],
        "steps": pair.k,
        "state": pair.ctl.state,
        "rx_ids": {side: {f"{k:03X}": v for k, v in sorted(ids.items())}
                   for side, ids in pair.rx_ids.items()},
        "torque_frames_sent": sum(len(r["torques"]) for r in pair.log),
    }


@case(budget_s=240)
def case_runtime_link_down() -> dict:
    """vcan0 down under the controller's reply: bus-error fault, zero torque, re-arm."""

    def inject(pair, limit):
        try:
            row = pair.step(before_reply=lambda: sh("ip", "link", "set", "dev", CHANNEL, "down"))
        finally:
            sh("ip", "link", "set", "dev", CHANNEL, "up")
        return row if row["fault"] else pair.run_until(lambda r: r["fault"], limit)

    return _fault_and_rearm(inject, lambda: None)


@case(budget_s=240)
def case_runtime_enobufs() -> dict:
    """A full tbf qdisc under the controller's reply: counted, bus_error:enobufs, re-arm."""
    flood_sent = []

    def fill():
        # 100 bit/s: one 16-byte frame leaves the full queue every 1.3 s, so the queue is
        # still full when the reply comes (at 10 kbit/s one left every 13 ms, and a guest
        # descheduled that long between the two under load got its reply out)
        sh("tc", "qdisc", "replace", "dev", CHANNEL, "root", "tbf",
           "rate", "100bit", "burst", "200", "limit", "400")
        flooder = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
        flooder.bind((CHANNEL,))
        frame = struct.pack("=IB3x8s", 0x7FF, 8, bytes(8))
        n = 0
        for _ in range(500):
            try:
                flooder.send(frame, socket.MSG_DONTWAIT)
                n += 1
            except OSError:
                break
        flooder.close()
        flood_sent.append(n)

    def inject(pair, limit):
        # filled again before each reply until the fault (the first fill's count is kept)
        for _ in range(6):
            row = pair.step(before_reply=fill)
            if row["fault"]:
                return row
        return None

    try:
        out = _fault_and_rearm(inject, lambda: sh("tc", "qdisc", "del", "dev", CHANNEL, "root"))
    finally:
        sh("tc", "qdisc", "del", "dev", CHANNEL, "root")
    out["flood_frames_queued"] = flood_sent
    return out


@case(budget_s=240)
def case_runtime_netem_stale() -> dict:
    """netem delays only the IMU frames (prio + canid ematch): sensor_stale, re-arm."""
    imu_ids = ["0x104", "0x144", "0x184"]
    added: list[str] = []

    def inject(pair, limit):
        for argv in (
            ["tc", "qdisc", "add", "dev", CHANNEL, "root", "handle", "1:", "prio"],
            ["tc", "qdisc", "add", "dev", CHANNEL, "parent", "1:3", "handle", "30:",
             "netem", "delay", "500ms"],
            ["tc", "filter", "add", "dev", CHANNEL, "parent", "1:", "basic", "match",
             "canid(" + " ".join(f"sff {i}" for i in imu_ids) + ")", "flowid", "1:3"],
        ):
            res = sh(*argv)
            added.append(f"{res.returncode} {res.stderr.strip()}")
        return pair.run_until(lambda r: r["fault"], limit)

    try:
        out = _fault_and_rearm(inject, lambda: sh("tc", "qdisc", "del", "dev", CHANNEL, "root"),
                               limit=3000)
    finally:
        sh("tc", "qdisc", "del", "dev", CHANNEL, "root")
    out["tc"] = added
    return out


# -- controller and emulator as separate processes, lock-step on vcan1 ---------------------

LOCKSTEP_CHANNEL = "vcan1"
REALTIME_TABLES = """
[runtime]
timing = "realtime"
rate_hz = 50.0
stale_periods = 50
overrun_limit = 100000
e2e_reject_limit = 1000

[imu]
rate_hz = 50.0

[encoders]
rate_hz = 50.0
"""


def _receivers(dev: str) -> int:
    """CAN receive-list entries of ``dev``: one more once a process has bound a socket."""
    total = 0
    for path in Path("/proc/net/can").glob("rcvlist_*"):
        total += sum(1 for line in path.read_text().splitlines() if line.split()[:1] == [dev])
    return total


class LockstepProcesses:
    """``firmware-py run`` and ``hil-bench emulate`` on vcan1 with ``candump -L`` beside.

    Started in a thread before the other cases (they use vcan0), collected at the end:
    the two processes take minutes to load under TCG.  Both start at once, one interpreter
    loading on each virtual CPU: the emulator sends nothing before the controller's first
    status frame (``run_emulator_lockstep`` waits for it), so no step frame is sent
    before anyone listens.
    """

    def __init__(self, scenario: str | None = None, channel: str = "vcan1",
                 prefix: str = "") -> None:
        self.out = Path(os.environ.get("VMCAN_OUT", "/tmp"))
        self.scenario = scenario or os.environ.get("VMCAN_SCENARIO", str(
            Path(__file__).resolve().parents[2] / "hil_bench" / "scenarios" / "ball_robot.toml"))
        self.duration = os.environ.get("VMCAN_DURATION", "0.4")
        self.channel = channel
        self.prefix = prefix
        self.result: dict = {}
        self.procs: list = []   # subprocess.Popen or forkserver.Child
        self.lockstep_done = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def start(self) -> None:
        self.thread.start()

    def _run(self) -> None:
        t0 = time.monotonic()
        r: dict = {"scenario": self.scenario, "duration": self.duration}
        bus_args = ["--config", self.scenario, "--interface", "socketcan",
                    "--channel", self.channel, "--lockstep"]
        log_path = self.out / (self.prefix + "lockstep_candump.log")
        with open(log_path, "w") as sink, \
                open(self.out / (self.prefix + "controller.txt"), "w") as ctl_out, \
                open(self.out / (self.prefix + "emulator.txt"), "w") as emu_out:
            dump = subprocess.Popen([*CANDUMP_LOG, self.channel], stdout=sink)
            time.sleep(0.5)
            ctl = spawn(
                ["firmware-py", "run", *bus_args, "--idle-timeout", "300",
                 "--record", str(self.out / (self.prefix + "controller_record.log"))],
                stdout=ctl_out, stderr=subprocess.STDOUT)
            self.procs += [dump, ctl]
            emu = spawn(
                ["hil-bench", "emulate", *bus_args, "--duration", self.duration,
                 "--timeout", "300",
                 "--record", str(self.out / (self.prefix + "emulator_record.log"))],
                stdout=emu_out, stderr=subprocess.STDOUT)
            self.procs.append(emu)
            r["emulator_rc"] = emu.wait(timeout=900)
            r["emulator_done_s"] = round(time.monotonic() - t0, 1)
            time.sleep(1.0)
            ctl.send_signal(signal.SIGTERM)
            try:
                r["controller_rc"] = ctl.wait(timeout=60)
            except subprocess.TimeoutExpired:
                ctl.kill()
                r["controller_rc"] = "killed"
            time.sleep(0.3)
            dump.send_signal(signal.SIGINT)
            r["candump_rc"] = dump.wait(timeout=10)
        r["log"] = str(log_path)
        r["controller_output"] = (self.out / (self.prefix + "controller.txt")
                                  ).read_text()[-3000:]
        r["emulator_output"] = (self.out / (self.prefix + "emulator.txt")).read_text()[-3000:]
        r["seconds"] = round(time.monotonic() - t0, 1)
        self.result = r
        self.lockstep_done.set()

    def collect(self, timeout_s: float) -> dict:
        """The lock-step result (raises TimeoutError when the processes are still running)."""
        end = time.monotonic() + timeout_s
        while not self.lockstep_done.wait(timeout=0.5):
            if not self.thread.is_alive():     # the lock-step part raised
                return self.result
            if time.monotonic() > end:
                self._kill_all()
                raise TimeoutError(
                    f"controller/emulator processes still running after {timeout_s:.0f} s "
                    f"(killed, so the next case has the machine)\n{self._tails()}")
        self.thread.join(timeout=max(0.0, end - time.monotonic()))
        return dict(self.result)

    def _kill_all(self) -> None:
        for proc in self.procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait(timeout=10)

    def _tails(self) -> str:
        parts = []
        for side in ("controller", "emulator"):
            path = self.out / f"{self.prefix}{side}.txt"
            text = path.read_text(errors="replace")[-1500:] if path.exists() else "(none)"
            parts.append(f"--- {side} output, tail ---\n{text}")
        return "\n".join(parts)


def realtime_scenario_text(source: str | Path) -> str:
    """The real-time case's scenario: ``source`` with a 500 Hz plant and
    :data:`REALTIME_TABLES` (also what ``benchmarks/bench_realtime_pair.py`` runs)."""
    text = Path(source).read_text()
    if "plant_hz = 2000.0" not in text:
        raise ValueError(f"{source}: no 'plant_hz = 2000.0' to lower")
    return text.replace("plant_hz = 2000.0", "plant_hz = 500.0") + REALTIME_TABLES


def realtime_processes(timeout_s: float) -> dict:
    """Both processes on the wall clock (the native scenario on vcan1), each recording its
    side, candump beside: the traces' time base.

    50 Hz and a 500 Hz plant: what the software-emulated guest sustains; loose fault
    thresholds, since this is about stamps, not about the guest's speed. The kernels are
    those of the lock-step run, loaded from the host-filled cache. The controller starts
    first and the emulator once the controller's socket is bound (as for the lock-step
    pair): two interpreters loading at once under TCG take each other's CPU, and an
    emulator waiting for a controller that is still importing never releases the robot.
    """
    out = Path(os.environ.get("VMCAN_OUT", "/tmp"))
    source = os.environ.get("VMCAN_SCENARIO", str(
        Path(__file__).resolve().parents[2] / "hil_bench" / "scenarios" / "ball_robot.toml"))
    end = time.monotonic() + timeout_s
    scenario = out / "realtime.toml"
    scenario.write_text(realtime_scenario_text(source))
    bus_args = ["--config", str(scenario), "--interface", "socketcan",
                "--channel", LOCKSTEP_CHANNEL, "--realtime"]
    r: dict = {"scenario": str(scenario)}
    paths = {name: out / f"realtime_{name}.log" for name in ("controller", "emulator", "candump")}
    t0 = time.monotonic()
    with open(paths["candump"], "w") as sink, \
            open(out / "rt_controller.txt", "w") as ctl_out, \
            open(out / "rt_emulator.txt", "w") as emu_out:
        dump = subprocess.Popen([*CANDUMP_LOG, LOCKSTEP_CHANNEL], stdout=sink)
        time.sleep(0.5)
        baseline = _receivers(LOCKSTEP_CHANNEL)
        r["wall_start"] = time.time()
        ctl = spawn(
            ["firmware-py", "-v", "run", *bus_args, "--record", str(paths["controller"])],
            stdout=ctl_out, stderr=subprocess.STDOUT)
        while ctl.poll() is None and _receivers(LOCKSTEP_CHANNEL) <= baseline \
                and time.monotonic() < end:
            time.sleep(0.2)
        r["controller_bound_s"] = round(time.monotonic() - t0, 1)
        # the emulator gives up on its own (exit 1, "never released") when the
        # controller, still loading its kernels after binding, never arms it in time
        startup = max(60.0, end - time.monotonic() - 60.0)
        r["emulator_startup_timeout_s"] = round(startup, 1)
        emu = spawn(
            ["hil-bench", "-v", "emulate", *bus_args, "--duration", "3.0",
             "--startup-timeout", f"{startup:.0f}", "--record", str(paths["emulator"])],
            stdout=emu_out, stderr=subprocess.STDOUT)
        try:
            r["emulator_rc"] = emu.wait(timeout=startup + 60.0)
        except subprocess.TimeoutExpired:   # never released: the controller never armed
            emu.send_signal(signal.SIGTERM)
            r["emulator_rc"] = (f"stopped after {time.monotonic() - t0:.0f} s "
                                f"({emu.wait(timeout=30)})")
        r["emulator_done_s"] = round(time.monotonic() - t0, 1)
        ctl.send_signal(signal.SIGTERM)
        try:
            r["controller_rc"] = ctl.wait(timeout=60)
        except subprocess.TimeoutExpired:
            ctl.kill()
            r["controller_rc"] = "killed"
        r["wall_end"] = time.time()
        time.sleep(0.3)
        dump.send_signal(signal.SIGINT)
        r["candump_rc"] = dump.wait(timeout=10)
    r.update({f"{name}_log": str(path) for name, path in paths.items()})
    r["controller_output"] = (out / "rt_controller.txt").read_text()[-3000:]
    r["emulator_output"] = (out / "rt_emulator.txt").read_text()[-3000:]
    return r
