"""The native drive family: motor controllers that speak ``sphere.dbc``.

A TorqueCmd per drive every period (mode TORQUE only when running, else IDLE with zero
torque, so the drives' watchdog is fed in every state), ArmCmd for arm / disarm /
release, the drives' MotorStatus heartbeat (FAULT or ESTOP while armed or running is
``motor_fault:<node>:<code>``, silence for ``[runtime] motor_heartbeat_timeout_s`` is
``motor_fault:<node>:heartbeat``), DISARM after a fault found by the supervision. The
drives' Encoder frames carry the joint angle in the model's coordinates already: they are
the joint samples as they come. The drives act on the contract's EStop frame themselves.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from typing import Any

import can

import can_protocol as cp
from firmware_py.config.drives import DrivesConfig
from firmware_py.config.runtime import RuntimeConfig
from firmware_py.drives.base import DriveFamily, DriveHost

__all__ = ["SphereDrives"]


# enum members of every tick, looked up once (``cp.TorqueMode.TORQUE`` is a descriptor
# call in Python 3.11)
_TORQUE, _IDLE = cp.TorqueMode.TORQUE, cp.TorqueMode.IDLE
# a drive's states that fault the controller (every heartbeat tests them)
_DRIVE_DOWN = (cp.MotorState.FAULT, cp.MotorState.ESTOP)

log = logging.getLogger(__name__)


class SphereDrives(DriveFamily):
    """Drives on the sphere contract, node ids ``[bus] motors``."""

    checks_mac = True

    def __init__(self, drives: DrivesConfig, config: Any, host: DriveHost) -> None:
        super().__init__(drives, config, host)
        self.bus = getattr(config, "bus", None) or cp.BusConfig()
        self.motors = tuple(self.bus.motors)
        self.tx: cp.Sender = host.contract_sender()
        rt = getattr(config, "runtime", None) or RuntimeConfig()
        self.heartbeat_timeout = rt.motor_heartbeat_timeout_s
        #: last MotorStatus per node [s]
        self.seen: dict[int, float] = {n: -math.inf for n in self.motors}
        self._joint_of = {n: j for j, n in enumerate(self.motors)}
        # the host's calls of every frame, bound once
        self._sample = host.joint_sample
        self._drive_fault = host.drive_fault

    def contract_handlers(self) -> dict[type, Callable[[Any, float], None]]:
        return {cp.Encoder: self._take_encoder, cp.MotorStatus: self._take_motor_status}

    def _take_encoder(self, value: cp.Encoder, now: float) -> None:
        j = self._joint_of.get(value.node)
        if j is not None:
            self._sample(j, value.angle_rad, value.velocity_rad_s, now)

    def _take_motor_status(self, value: cp.MotorStatus, now: float) -> None:
        seen = self.seen
        if value.node in seen:
            seen[value.node] = now
            if value.state in _DRIVE_DOWN and self.host.state in ("armed", "running"):
                self._drive_fault(f"motor_fault:{value.node}:{value.fault.name.lower()}",
                                  value.node)

    def may_arm(self, now: float) -> bool:
        # an arm before every drive's heartbeat is heard would fault on the next tick
        # (motor_fault:<node>:heartbeat): refuse it and say which drive is silent
        timeout = self.heartbeat_timeout
        if timeout > 0:
            silent = [n for n, seen in self.seen.items() if now - seen > timeout]
            if silent:
                log.warning("arm refused: no MotorStatus from drive %s in the last %.3g s",
                            ", ".join(map(str, silent)), timeout)
                return False
        return True

    def command(self, command: cp.ArmCommand, now: float) -> list[can.Message]:
        arm_cmd = self.tx.arm_cmd
        return [arm_cmd(n, command, timestamp=now) for n in self.motors]

    def supervise(self, now: float, before: str, state: str) -> list[can.Message]:
        timeout = self.heartbeat_timeout
        if timeout > 0 and (state == "armed" or state == "running"):
            for node, seen in self.seen.items():
                if now - seen > timeout:
                    self.host.drive_fault(f"motor_fault:{node}:heartbeat", node)
                    break
        if (before == "armed" or before == "running") and self.host.state == "fault":
            return self.command(cp.ArmCommand.DISARM, now)
        return []

    def torque_frames(self, tau: list[float], running: bool, now: float) -> list[can.Message]:
        return self.tx.torque_cmds(self.motors, tau, _TORQUE if running else _IDLE, now)

    def shutdown_frames(self, now: float) -> list[can.Message]:
        frames = [self.tx.torque_cmd(n, 0.0, mode=cp.TorqueMode.IDLE, timestamp=now)
                  for n in self.motors]
        return frames + self.command(cp.ArmCommand.DISARM, now)

    @classmethod
    def receive_ids(cls, drives: DrivesConfig, bus: cp.BusConfig) -> list[int]:
        F = cp.Function
        return [cp.frame_id(bus, f, n) for n in bus.motors for f in (F.ENCODER, F.MOTOR_STATUS)]
