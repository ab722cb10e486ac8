"""The emulated robot with two CubeMars AK drives in MIT mode instead of sphere-contract
drives.

Same plant, IMU, lock-step and operator as :class:`hil_bench.emulator.core.EmulatorCore`
(a subclass: only the drives and their frames differ). On the bus it answers as an AK
drive does (docs/drives.md, DRIVES.md §4): classic 11-bit frames, a command or a special
frame of 8 bytes on the motor's CAN id, one 8-byte reply per frame taken on the master
id (``[drives] host_id``) with the motor id in byte 0, the position wrapped to the
model's ``+-p_max`` and every value quantised by :mod:`can_protocol.cubemars`; a frame of
another length is not taken and not answered; after a set-zero frame the drive is silent
for ``zero_silence_s``. It sends nothing of its own accord. Position is the output
shaft's, ``direction * gear * q + 2 pi zero_offset_turns`` less the set-zero shift;
velocity ``direction * gear * dq`` plus noise. Modes, error, CAN timeout and torque path:
:mod:`hil_bench.emulator.cubemars.drive`. The sphere contract's motor frames are not the
AK drives' language and are ignored.

Injected faults (``[cubemars_emulator] faults``) start at plant time ``start_s``.
"""

from __future__ import annotations

import dataclasses
import logging
import math

import can
import numpy as np

import can_protocol as cp
import can_protocol.cubemars as cm
from firmware_py.config.typed import ConfigError
from hil_bench.emulator.core import EmulatorCore
from hil_bench.emulator.cubemars.config import ERROR_CODES, CubeMarsEmulatorConfig
from hil_bench.emulator.cubemars.drive import CubeMarsDrive

__all__ = ["CubeMarsEmulatorCore", "cubemars_receive_filters"]

log = logging.getLogger(__name__)

_TWO_PI = 2.0 * math.pi
_HOT_C = 90


def cubemars_receive_filters(scenario) -> list[dict[str, int]]:
    """Kernel filters of the CubeMars bench: the frames to its drives (their CAN ids) and
    the controller's status, step-done and E-stop frames of the contract."""
    bus = getattr(scenario, "bus", None) or cp.BusConfig()
    F = cp.Function
    ids = {cp.frame_id(bus, f, bus.controller)
           for f in (F.CONTROLLER_STATUS, F.STEP_DONE, F.ESTOP)}
    ids.update(j.node for j in scenario.drives.joints)
    return [{"can_id": i, "can_mask": 0x7FF, "extended": False} for i in sorted(ids)]


class CubeMarsEmulatorCore(EmulatorCore):
    """The emulated robot, its drives two CubeMars AK actuators (``[drives]`` as wired,
    ``[cubemars_emulator]`` as configured on the drives)."""

    def __init__(self, scenario, **kwargs) -> None:
        drives = getattr(scenario, "drives", None)
        if drives is None or drives.kind != "cubemars" or len(drives.joints) != 2:
            raise ConfigError("drives: the CubeMars emulator needs [drives] kind = "
                              "\"cubemars\" with two [[drives.joints]]")
        if drives.actuator not in cm.MODELS:
            raise ConfigError(f"drives.actuator: {drives.actuator!r} is not one of "
                              f"{sorted(cm.MODELS)}")
        super().__init__(scenario, **kwargs)
        self.ccfg: CubeMarsEmulatorConfig = (getattr(scenario, "cubemars_emulator", None)
                                             or CubeMarsEmulatorConfig())
        cfg = self.ccfg
        self.ranges = cm.MODELS[drives.actuator]
        self.master_id = drives.host_id
        self.units = [CubeMarsDrive(cfg, j, self.ranges, self._shaft_of(k))
                      for k, j in enumerate(drives.joints)]
        self.drives = self.units                      # the plant integration's drives
        self.nodes = tuple(j.node for j in drives.joints)
        self.by_node = dict(zip(self.nodes, self.units, strict=True))
        self._held = False
        self.enc_period = math.inf                    # replies only to frames
        self.motors_cfg = dataclasses.replace(self.motors_cfg, status_period_s=1e9)
        # the compiled fine steps (EmulatorCore._fine_steps): a drive's torque is of its
        # output shaft, the joint's direction * gear ratio times it (CubeMarsDrive.applied)
        self._fs_drv[4] = [j.direction * j.gear_ratio for j in drives.joints]
        self._fs_par[1] = cfg.current_lag_s
        self._noise = self.imu.noise and cfg.vel_noise_rad_s > 0.0
        self._rng = np.random.default_rng(cfg.seed)
        self._answers: list[bytes] = []
        self._error_faults = [(f, ERROR_CODES[f.kind]) for f in cfg.faults
                              if f.kind in ERROR_CODES]
        self.injected_at: dict[int, float] = {}
        for f in cfg.faults:
            if f.node not in self.by_node:
                raise ConfigError(f"cubemars_emulator.faults: node {f.node} is none of the "
                                  f"drives' ids {list(self.nodes)}")

    def _shaft_of(self, k: int):
        def shaft() -> tuple[float, float]:
            jd = self.scenario.drives.joints[k]
            s = jd.direction * jd.gear_ratio
            y = self.plant.y
            return (s * float(y[9 + k]) + _TWO_PI * jd.zero_offset_turns,
                    s * float(y[11 + k]))
        return shaft

    # -- frames in ----------------------------------------------------------------------
    def handle(self, msg: can.Message, now: float) -> None:
        if msg.is_extended_id or msg.arbitration_id not in self.by_node:
            super().handle(msg, now)
            return
        node = msg.arbitration_id
        drive = self.by_node[node]
        if (self.faults.silent(now) or self._active("command_loss", node)
                or now < drive.silent_until or msg.is_remote_frame or len(msg.data) != 8):
            return
        drive.take(bytes(msg.data), now)
        self.commands += 1
        self._maybe_release(now)
        if now >= drive.silent_until and not self._active("reply_stop", node):
            self._answers.append(self._reply(drive))

    # the contract's motor frames are not the AK drives' language
    def _take_torque(self, value: cp.TorqueCmd, now: float) -> None:
        return None

    def _take_arm(self, value: cp.ArmCmd, now: float) -> None:
        return None

    def _take_estop(self, value: cp.EStop, now: float) -> None:
        return None

    # -- replies ------------------------------------------------------------------------
    def reported(self, drive: CubeMarsDrive) -> tuple[float, float]:
        """The position [rad, wrapped to the model's range] and velocity [rad/s] the drive
        reports now (before quantisation)."""
        p, v = drive.shaft()
        if self._noise:
            v += self.ccfg.vel_noise_rad_s * float(self._rng.standard_normal())
        return cm.wrap_position(p - drive.zero_shift, self.ranges.p_max), v

    def _reply(self, drive: CubeMarsDrive) -> bytes:
        pos, vel = self.reported(drive)
        temp = _HOT_C if drive.error == ERROR_CODES["over_temperature"] \
            else self.ccfg.temperature_c
        return cm.pack_reply(drive.joint.node, pos, vel, drive.torque, temp, drive.error,
                             self.ranges)

    # -- plant integration --------------------------------------------------------------
    def _fine_rows(self, t: float, t_end: float) -> bool:
        """The drives' rows for the compiled fine steps: each in motor mode with Kp = Kd
        = 0 and its CAN timeout not due within the span, or out of motor mode (no
        torque); a position or velocity term, and a slipping plant, take the general
        loop."""
        if self.plant.slips:
            return False
        torque, target, armed, lim = self._fs_rows[:4]
        for j, d in enumerate(self.units):
            if not d.motor_mode:
                armed[j] = 0.0
                continue
            if not d.pure_torque or not t_end < d.watchdog_deadline - 1e-12:
                return False
            torque[j] = d.torque
            target[j] = d.command.torque
            lim[j] = d.limit
            armed[j] = 1.0
        return True

    def _fine_done(self) -> None:
        reached = self._fs_drv[0].tolist()
        for j, d in enumerate(self.units):
            d.torque = reached[j] if d.motor_mode else 0.0

    # -- faults -------------------------------------------------------------------------
    def _active(self, kind: str, node: int) -> bool:
        if self.t_release is None or not self.ccfg.faults:
            return False
        t = self.t - self.t_release
        return any(f.kind == kind and f.node == node and f.active(t) for f in self.ccfg.faults)

    def _inject(self, now: float) -> None:
        if self.t_release is None:
            return
        t = now - self.t_release
        for f in self.ccfg.faults:
            if f.node not in self.injected_at and f.start_s <= t + 1e-9:
                self.injected_at[f.node] = now
                log.info("injected %s on CubeMars %d at plant time %.4f s", f.kind, f.node, t)
        codes = dict.fromkeys(self.nodes, 0)
        for f, code in self._error_faults:
            if f.active(t + 1e-9):
                codes[f.node] = code
        for node, code in codes.items():
            drive = self.by_node[node]
            if code != drive.error:
                drive.set_error(code, now)

    # -- frames out ---------------------------------------------------------------------
    def advance(self, now: float) -> list[can.Message]:
        if self.ccfg.faults:
            self._inject(now)
        mid = self.master_id
        out = [cm.message(mid, data, timestamp=now) for data in self._answers]
        self._answers.clear()
        out += super().advance(now)
        self._maybe_release(now)
        return out

    def _encoder_frames(self, t: float, out: list[can.Message]) -> None:
        return None

    def _status_frames(self, t: float, out: list[can.Message]) -> None:
        return None
