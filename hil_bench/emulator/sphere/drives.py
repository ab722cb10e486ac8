"""The emulated drives of the native family: two motor controllers on the sphere contract.

Each drive is a :class:`~hil_bench.emulator.motors.MotorDrive` (lag, delay, clamp,
watchdog, ``[motors]``) on node ``[bus] motors``: it takes the contract's TorqueCmd,
ArmCmd and EStop, and sends its MotorStatus heartbeat every ``[motors] status_period_s``
and the joint encoders' Encoder frames at ``[encoders] rate_hz`` (the sensor model of
:class:`~hil_bench.emulator.sensors.EncoderModel`: quantisation, noise, the frame's
ranges). Its frames pass the bench's fault injector (streams ``encoder`` and
``motor_status``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import can
import numpy as np

import can_protocol as cp
from firmware_py.config.sensors import EncoderSpec
from hil_bench.emulator.config import MotorsConfig
from hil_bench.emulator.drives import EmulatedDrives, EmulatorHost, FineRows
from hil_bench.emulator.frame_values import FRAME_LIMITS, encoder_values
from hil_bench.emulator.motors import MotorDrive
from hil_bench.emulator.sensors import EncoderModel

__all__ = ["SphereEmulatedDrives", "MOTOR_STATE", "MOTOR_FAULT", "receive_filters"]

MOTOR_STATE = {"idle": cp.MotorState.DISARMED, "closed_loop": cp.MotorState.ARMED,
               "fault": cp.MotorState.FAULT, "estop": cp.MotorState.ESTOP}
MOTOR_FAULT = {"none": cp.MotorFault.NONE, "watchdog": cp.MotorFault.WATCHDOG,
               "estop": cp.MotorFault.ESTOP, "overtorque": cp.MotorFault.OTHER}
_TORQUE = cp.TorqueMode.TORQUE   # looked up once: per command, an enum access is a call
_TORQUE_CONSTANT = 0.1     # N m / A, for the reported q-axis current
_BUS_VOLTAGE = 24.0        # V


def _clip(x: float, limit: float) -> float:
    return limit if x > limit else -limit if x < -limit else x


def receive_filters(bus: cp.BusConfig) -> list[dict[str, int]]:
    """python-can ``can_filters`` for exactly the frames the emulated robot consumes."""
    F = cp.Function
    wanted = [(F.TORQUE_CMD, n) for n in bus.motors] + [(F.ARM_CMD, n) for n in bus.motors]
    wanted += [(F.ESTOP, bus.controller), (F.ESTOP, bus.bench),
               (F.CONTROLLER_STATUS, bus.controller), (F.STEP_DONE, bus.controller)]
    ids = sorted({cp.frame_id(bus, f, n) for f, n in wanted})
    return [{"can_id": i, "can_mask": 0x7FF, "extended": False} for i in ids]


class SphereEmulatedDrives(EmulatedDrives):
    """The native drives of a scenario (``[motors]``, ``[encoders]``, ``[bus] motors``);
    ``noise`` and ``seed`` are the encoder model's (the core's seed + 1)."""

    def __init__(self, scenario: Any, host: EmulatorHost, *, noise: bool = True,
                 seed: int = 2) -> None:
        super().__init__(scenario, host)
        self.cfg = getattr(scenario, "motors", None) or MotorsConfig()
        bus = getattr(scenario, "bus", None) or cp.BusConfig()
        self.drives = [MotorDrive(self.cfg) for _ in bus.motors]
        self.models = self.drives
        self.nodes = tuple(bus.motors)
        self._drive_of = dict(zip(self.nodes, self.drives, strict=True))
        self.held = self.cfg.lag_s == 0.0 and self.cfg.delay_s == 0.0
        enc_spec = getattr(scenario, "encoders", None) or EncoderSpec()
        self.enc = EncoderModel(enc_spec, seed=seed, noise=noise)
        self.encoder_period = 1.0 / enc_spec.rate_hz
        self.status_period = self.cfg.status_period_s
        self.tx = host.contract_sender()
        # the host's calls of every frame, bound once
        self._silent = host.silent
        self._taken = host.command_taken
        self._emit = host.emit
        self._values = np.empty(4)
        spec = self.enc.spec
        self._enc_args = (spec.angle_lsb, spec.rate_noise_std, spec.rate_range)
        # the sample kernel compiled now, on scratch buffers without a draw: the first
        # call would otherwise stall the real-time loop for a JIT compilation
        encoder_values(np.zeros(13), self.enc.no_draws, False, *self._enc_args, FRAME_LIMITS,
                       np.empty(4))

    # -- frames in ----------------------------------------------------------------------
    def contract_handlers(self) -> dict[type, Callable[[Any, float], None]]:
        return {cp.TorqueCmd: self._take_torque, cp.ArmCmd: self._take_arm,
                cp.EStop: self._take_estop}

    def _take_torque(self, value: cp.TorqueCmd, now: float) -> None:
        drive = self._drive_of.get(value.node)
        if drive is not None and not self._silent(now):
            drive.command(value.torque_nm if value.mode == _TORQUE else 0.0, now)
            self._taken()

    def _take_arm(self, value: cp.ArmCmd, now: float) -> None:
        if value.node in self.nodes and not self.host.silent(now):
            drive = self.drives[self.nodes.index(value.node)]
            if value.command == cp.ArmCommand.ARM:
                drive.arm(now)
                self.host.maybe_release(now)
            elif value.command == cp.ArmCommand.DISARM:
                drive.disarm()
            elif value.command == cp.ArmCommand.CLEAR_FAULT and drive.state == "fault":
                drive.disarm()
            elif value.command == cp.ArmCommand.RELEASE_ESTOP:
                drive.release()

    def _take_estop(self, value: cp.EStop, now: float) -> None:
        for drive in self.drives:
            drive.estop()

    # -- frames out ---------------------------------------------------------------------
    def encoder_frames(self, t: float, out: list[can.Message]) -> None:
        enc = self.enc
        values = self._values
        lsb, rate_std, rate_range = self._enc_args
        encoder_values(self.host.plant_y, enc.draws(), enc.noisy, lsb, rate_std, rate_range,
                       FRAME_LIMITS, values)
        a0, a1, r0, r1 = values.tolist()
        encoder = self.tx.encoder
        n0, n1 = self.nodes
        emit = self._emit
        emit(out, "encoder", encoder(n0, a0, r0, t), t)
        emit(out, "encoder", encoder(n1, a1, r1, t), t)

    def status_frames(self, t: float, out: list[can.Message]) -> None:
        emit = self._emit
        for node, drive in zip(self.nodes, self.drives, strict=True):
            torque = _clip(drive.applied(), 30.0)
            current = _clip(torque / _TORQUE_CONSTANT, 40.0)
            msg = self.tx.motor_status(node, MOTOR_STATE[drive.state], MOTOR_FAULT[drive.fault],
                                       torque, current, _BUS_VOLTAGE, timestamp=t)
            emit(out, "motor_status", msg, t)

    # -- the compiled fine steps --------------------------------------------------------
    def fine_limits(self) -> tuple[Sequence[float] | float, Sequence[float] | float, float]:
        return self.cfg.torque_limit_nm, 1.0, self.cfg.lag_s

    def fine_rows(self, t: float, t_end: float, rows: FineRows) -> bool:
        """The drives' rows: each in closed loop with its watchdog not due and no delayed
        command becoming due within the span (MotorDrive.step's tests), or not in closed
        loop (no torque)."""
        drives = self.drives
        for d in drives:
            if d.state == "closed_loop" and not d.quiet_through(t, t_end):
                return False
        torque, target, armed = rows[0], rows[1], rows[2]
        for j, d in enumerate(drives):
            if d.state != "closed_loop":
                armed[j] = 0.0
                continue
            # commands already due are taken by the first fine step, as MotorDrive.step does
            target[j] = d.take_due(t)
            torque[j] = d.torque
            armed[j] = 1.0
        return True

    def fine_done(self, reached: list[float]) -> None:
        for j, d in enumerate(self.drives):
            if d.state == "closed_loop":
                d.torque = reached[j]

    @classmethod
    def receive_filters(cls, scenario: Any) -> list[dict[str, int]]:
        return receive_filters(getattr(scenario, "bus", None) or cp.BusConfig())
