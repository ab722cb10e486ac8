"""Controller core and emulator core in lock-step, each on its own bus, in one thread.

Used by ``guest_cases.py`` for the runtime's fault policy on real SocketCAN (interface
down, a full transmit queue, delayed sensor frames) and for the in-process virtual-bus
reference run.  The two cores only meet on the bus: the controller side holds a
``LockstepServer`` and sends through the runtime's ``send_frames`` (which turns a failed
send into the core's bus-error fault), the bench side a ``LockstepBench``.  Steps are
interleaved in one thread so that a fault can be injected between two exact steps.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import can

import can_protocol as cp
from firmware_py.control.registry import load_controller_config
from firmware_py.runtime.core import ControllerCore
from firmware_py.runtime.lockstep import LockstepServer
from firmware_py.runtime.loop import send_frames
from hil_bench.emulator.core import EmulatorCore
from hil_bench.emulator.lockstep import LockstepBench
from hil_bench.scenario import load_scenario

SCENARIO = Path(__file__).resolve().parents[2] / "hil_bench" / "scenarios" / "ball_robot.toml"


class Pair:
    """A lock-step controller/emulator pair on two bus objects (same channel)."""

    def __init__(self, ctl_bus: can.BusABC, emu_bus: can.BusABC, *,
                 scenario: Path = SCENARIO, reply_timeout_s: float = 1.0) -> None:
        self.ctl = ControllerCore(load_controller_config(scenario))
        self.emu = EmulatorCore(load_scenario(scenario), noise=False)
        self.server = LockstepServer(self.ctl)
        self.bench = LockstepBench(self.emu)
        self.ctl_bus = ctl_bus
        self.emu_bus = emu_bus
        self.timeout = reply_timeout_s
        self.k = 0
        self.torque_ids = {cp.frame_id(self.emu.bus, cp.Function.TORQUE_CMD, n)
                           for n in self.emu.bus.motors}
        self.log: list[dict] = []
        self.rx_ids: dict[str, dict[int, int]] = {"controller": {}, "emulator": {}}
        self.recv_errors = {"controller": 0, "emulator": 0}
        self.bench_send_errors = 0

    def _bench_send(self, frames: list[can.Message]) -> None:
        for frame in frames:
            try:
                self.emu_bus.send(frame)
            except (can.CanError, OSError):
                self.bench_send_errors += 1

    def operator(self, command: cp.ArmCommand) -> None:
        """The operator's arm/disarm command to the controller, sent now."""
        self._bench_send([self.emu.tx.arm_cmd(self.emu.bus.controller, command,
                                              timestamp=self.bench.t_k)])

    def step(self, before_reply: Callable[[], None] | None = None) -> dict:
        """One lock-step step; ``before_reply`` runs after the controller ticked and
        before it sends (to break the link exactly there)."""
        k = self.k
        self.k += 1
        self._bench_send(self.bench.begin(k))
        torques: list[str] = []
        torque_nm: list[float] = []
        failed = 0
        served = False
        while True:
            msg = self._recv("controller")
            if msg is None:
                break
            self._count("controller", msg)
            out = self.server.feed(msg)
            if out is None:
                continue
            served = True
            if before_reply is not None:
                before_reply()
            cmds = [m for m in out if m.arbitration_id in self.torque_ids]
            torques = [f"{m.arbitration_id:03X}#{m.data.hex().upper()}" for m in cmds]
            torque_nm = [self._torque(m) for m in cmds]
            failed = send_frames(self.ctl, self.ctl_bus, out, self.server.t_k)
            break
        done = False
        while served and not done:
            msg = self._recv("emulator")
            if msg is None:
                break
            self._count("emulator", msg)
            done = self.bench.receive(msg)
        row = {
            "k": k, "served": served, "done": done, "state": self.ctl.state,
            "fault": self.ctl.fault_reason, "torques": torques, "torque_nm": torque_nm,
            "send_failed": failed,
            "applied": [round(float(x), 9) for x in self.emu.applied_torque],
        }
        self.log.append(row)
        return row

    def _recv(self, side: str) -> can.Message | None:
        """One frame or ``None``; a failing receive (interface down) is counted, not raised."""
        bus = self.ctl_bus if side == "controller" else self.emu_bus
        try:
            return bus.recv(timeout=self.timeout)
        except can.CanOperationError:
            self.recv_errors[side] += 1
            return None

    def _count(self, side: str, msg: can.Message) -> None:
        ids = self.rx_ids[side]
        ids[msg.arbitration_id] = ids.get(msg.arbitration_id, 0) + 1

    def _torque(self, msg: can.Message) -> float:
        _, node = cp.split_frame_id(self.emu.bus, msg.arbitration_id)
        cmd = cp.decode_torque_cmd(node, bytes(msg.data))
        return float(cmd.torque_nm) if cmd.mode == cp.TorqueMode.TORQUE else 0.0

    def run_until(self, predicate: Callable[[dict], bool], limit: int) -> dict | None:
        """Step until ``predicate(row)`` holds (that row) or ``limit`` steps (``None``)."""
        for _ in range(limit):
            row = self.step()
            if predicate(row):
                return row
        return None


def receive_filters(config: cp.BusConfig) -> dict[str, list[dict]]:
    """Kernel receive filters per side: the functions each one consumes, and the arm
    commands addressed to it (python-can filter dicts)."""

    def function(f: cp.Function) -> dict:
        return {"can_id": cp.frame_id(config, f, 0), "can_mask": 0x7C0, "extended": False}

    def exact(f: cp.Function, node: int) -> dict:
        return {"can_id": cp.frame_id(config, f, node), "can_mask": 0x7FF, "extended": False}

    F = cp.Function
    controller = [function(f) for f in (F.ESTOP, F.ENCODER, F.IMU_GYRO, F.IMU_ACCEL,
                                        F.IMU_MAG, F.STEP, F.MOTOR_STATUS)]
    controller.append(exact(F.ARM_CMD, config.controller))
    emulator = [function(f) for f in (F.ESTOP, F.TORQUE_CMD, F.STEP_DONE,
                                      F.CONTROLLER_STATUS)]
    emulator += [exact(F.ARM_CMD, n) for n in config.motors]
    return {"controller": controller, "emulator": emulator}


def torque_nonzero(row: dict) -> bool:
    """True when a torque command of the row asks for a non-zero torque."""
    return any(t != 0.0 for t in row["torque_nm"])
