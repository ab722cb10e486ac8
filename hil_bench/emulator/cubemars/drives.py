"""The emulated drives of the CubeMars family: two AK actuators in MIT mode.

The emulator core (:class:`hil_bench.emulator.core.EmulatorCore`) holds them instead of
sphere-contract drives; plant, IMU, lock-step and operator are the same. On the bus they
answer as an AK drive does (docs/drives.md, DRIVES.md §4): classic 11-bit frames, a
command or a special frame of 8 bytes on the motor's CAN id, one 8-byte reply per frame
taken on the master id (``[drives] host_id``) with the motor id in byte 0, the position
wrapped to the model's ``+-p_max`` and every value quantised by
:mod:`can_protocol.cubemars`; a frame of another length is not taken and not answered;
after a set-zero frame the drive is silent for ``zero_silence_s``. They send nothing of
their own accord. Position is the output shaft's, ``direction * gear * q + 2 pi
zero_offset_turns`` less the set-zero shift; velocity ``direction * gear * dq`` plus
noise. Modes, error, CAN timeout and torque path: :mod:`hil_bench.emulator.cubemars.drive`.
The sphere contract's motor frames are not the AK drives' language and are ignored.

Injected faults (``[cubemars_emulator] faults``) start at plant time ``start_s``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import can
import numpy as np

import can_protocol.cubemars as cm
from hil_bench.emulator.cubemars.config import ERROR_CODES, CubeMarsEmulatorConfig, CubeMarsFault
from hil_bench.emulator.cubemars.drive import CubeMarsDrive
from hil_bench.emulator.drives import EmulatedDrives, EmulatorHost, FineRows, contract_filters

__all__ = ["CubeMarsEmulatedDrives"]

_TWO_PI = 2.0 * math.pi
_HOT_C = 90


class CubeMarsEmulatedDrives(EmulatedDrives):
    """Two CubeMars AK drives (``[drives]`` as wired, ``[cubemars_emulator]`` as
    configured on the drives)."""

    fault_type = CubeMarsFault
    label = "CubeMars"
    table = "cubemars_emulator"
    config_type = CubeMarsEmulatorConfig

    def __init__(self, scenario: Any, host: EmulatorHost, *, noise: bool = True,
                 **_: Any) -> None:
        super().__init__(scenario, host)
        drives = self.two_joints(scenario, "cubemars")
        cfg = self.ccfg = self.own_config()
        self.ranges = cm.MODELS[drives.actuator]
        self.master_id = drives.host_id
        self.units = [CubeMarsDrive(cfg, j, self.ranges, self._shaft_of(k))
                      for k, j in enumerate(drives.joints)]
        self.models = self.units
        self.nodes = tuple(j.node for j in drives.joints)
        self.by_node = dict(zip(self.nodes, self.units, strict=True))
        self.held = False
        self._factor = [j.direction * j.gear_ratio for j in drives.joints]
        self._noise = noise and cfg.vel_noise_rad_s > 0.0
        self._rng = np.random.default_rng(cfg.seed)
        self._answers: list[bytes] = []
        self._error_faults = [(f, ERROR_CODES[f.kind]) for f in cfg.faults
                              if f.kind in ERROR_CODES]
        self.set_faults(cfg.faults, self.table, "the drives' ids")

    def _shaft_of(self, k: int) -> Callable[[], tuple[float, float]]:
        jd = self.scenario.drives.joints[k]
        factor = jd.direction * jd.gear_ratio
        zero = _TWO_PI * jd.zero_offset_turns
        host = self.host

        def shaft() -> tuple[float, float]:
            y = host.plant_y
            return factor * float(y[9 + k]) + zero, factor * float(y[11 + k])
        return shaft

    # -- frames in ----------------------------------------------------------------------
    def raw_handler(self) -> Callable[[can.Message, float], bool] | None:
        return self._handle

    def _handle(self, msg: can.Message, now: float) -> bool:
        if msg.is_extended_id:
            return False
        node = msg.arbitration_id
        drive = self.by_node.get(node)
        if drive is None:
            return False
        if (self.host.silent(now) or self.fault_active("command_loss", node)
                or now < drive.silent_until or msg.is_remote_frame or len(msg.data) != 8):
            return True
        drive.take(bytes(msg.data), now)
        self.host.command_taken()
        self.host.maybe_release(now)
        if now >= drive.silent_until and not self.fault_active("reply_stop", node):
            self._answers.append(self._reply(drive))
        return True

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

    # -- the compiled fine steps --------------------------------------------------------
    def fine_limits(self) -> tuple[Sequence[float] | float, Sequence[float] | float, float]:
        return [d.limit for d in self.units], self._factor, self.ccfg.current_lag_s

    def fine_rows(self, t: float, t_end: float, rows: FineRows) -> bool:
        """The drives' rows for the compiled fine steps: each in motor mode with Kp = Kd
        = 0 and its CAN timeout not due within the span, or out of motor mode (no
        torque); a position or velocity term takes the general loop."""
        torque, target, armed, lim = rows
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

    def fine_done(self, reached: list[float]) -> None:
        for j, d in enumerate(self.units):
            d.torque = reached[j] if d.motor_mode else 0.0

    # -- faults -------------------------------------------------------------------------
    def _errors(self, now: float) -> None:
        """The error code each drive reports at ``now``: an error fault's while it lasts."""
        t_release = self.host.t_release
        if t_release is None:
            return
        t = now - t_release + 1e-9
        codes = dict.fromkeys(self.nodes, 0)
        for f, code in self._error_faults:
            if f.active(t):
                codes[f.node] = code
        for node, code in codes.items():
            drive = self.by_node[node]
            if code != drive.error:
                drive.set_error(code, now)

    # -- frames out ---------------------------------------------------------------------
    def before_advance(self, now: float) -> list[can.Message]:
        self.inject(now)
        if self._error_faults:
            self._errors(now)
        mid = self.master_id
        out = [cm.message(mid, data, timestamp=now) for data in self._answers]
        self._answers.clear()
        return out

    def after_advance(self, now: float) -> None:
        self.host.maybe_release(now)

    @classmethod
    def receive_filters(cls, scenario: Any) -> list[dict[str, int]]:
        """The frames to its drives (their CAN ids) and the controller's status,
        step-done and E-stop frames of the contract."""
        out = contract_filters(scenario)
        out += [{"can_id": j.node, "can_mask": 0x7FF, "extended": False}
                for j in scenario.drives.joints]
        return sorted(out, key=lambda f: f["can_id"])
