"""The emulated drives of the moteus family: two moteus servos on CAN FD.

The emulator core (:class:`hil_bench.emulator.core.EmulatorCore`) holds them instead of
sphere-contract drives; plant, IMU, lock-step and operator are the same. On the bus they
answer as a moteus does (docs/drives.md, DRIVES.md §2-3): 29-bit ids ``prefix << 16 |
source << 8 | 0x8000 * reply | destination`` (destination 0x7F is every servo), the
register subframes of
:mod:`can_protocol.moteus` (counts in the low bits or as a varuint, every resolution and
its scaling), a write or read error subframe for a register it does not have, replies
only when the frame asks for one (the reply bit and at least one read), on ``prefix <<
16 | servo << 8 | requester``, as CAN FD padded with 0x50 to a valid length, or as a
classic frame to a classic request when the reply fits 8 bytes. It sends nothing of its
own accord. Modes, fault, watchdog and torque path: :mod:`hil_bench.emulator.moteus.servo`.
Position is motor side, ``direction * gear * q / 2 pi + zero_offset`` quantised to
``1 / encoder_counts`` rev; velocity ``direction * gear * dq / 2 pi`` plus noise. The
sphere contract's motor frames are not the moteus' language and are ignored.

Injected faults (``[moteus_emulator] faults``) start at plant time ``start_s``.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from typing import Any

import can
import numpy as np

import can_protocol as cp
import can_protocol.moteus as mo
from hil_bench.emulator.drive_faults import DriveFault
from hil_bench.emulator.drives import EmulatedDrives, EmulatorHost, FineRows
from hil_bench.emulator.moteus.config import FAULT_CODES, MoteusEmulatorConfig, MoteusFault
from hil_bench.emulator.moteus.servo import MoteusServo

__all__ = ["MoteusEmulatedDrives", "moteus_receive_filters"]

log = logging.getLogger(__name__)

_R = mo.Register
_WRITABLE = frozenset(range(0x020, 0x028))
_READABLE = frozenset({_R.MODE, _R.POSITION, _R.VELOCITY, _R.TORQUE, _R.Q_CURRENT,
                       _R.VOLTAGE, _R.TEMPERATURE, _R.FAULT}) | _WRITABLE
_TWO_PI = 2.0 * math.pi
_POSITION = int(mo.Mode.POSITION)
_NO_TORQUE = (int(mo.Mode.STOPPED), int(mo.Mode.FAULT))
#: the reads of can_protocol.moteus.QUERY, as _take collects them
_QUERY_READS = [(_R.MODE, mo.INT8), (_R.POSITION, mo.F32), (_R.VELOCITY, mo.F32),
                (_R.TORQUE, mo.F32), (_R.FAULT, mo.INT8)]
#: error code of a write / read error subframe for a register the servo does not have
#: (not documented by mjbots: a decision, docs/drives.md)
UNKNOWN_REGISTER = 1
_TORQUE_CONSTANT = 0.1


def moteus_receive_filters(scenario: Any) -> list[dict[str, int]]:
    """Kernel filters of the moteus bench: every frame to one of its servos (or to the
    broadcast id) with their prefixes, and the controller's status, step-done and E-stop
    frames of the contract."""
    bus = getattr(scenario, "bus", None) or cp.BusConfig()
    F = cp.Function
    ids = sorted({cp.frame_id(bus, f, bus.controller)
                  for f in (F.CONTROLLER_STATUS, F.STEP_DONE, F.ESTOP)})
    out = [{"can_id": i, "can_mask": 0x7FF, "extended": False} for i in ids]
    for j in scenario.drives.joints:
        for dest in (j.node, mo.BROADCAST):
            out.append({"can_id": j.can_prefix << 16 | dest, "can_mask": 0x1FFF007F,
                        "extended": True})
    return out


class MoteusEmulatedDrives(EmulatedDrives):
    """Two moteus servos (``[drives]`` as wired, ``[moteus_emulator]`` as configured on the
    servos)."""

    fault_type = MoteusFault
    label = "moteus"
    table = "moteus_emulator"
    config_type = MoteusEmulatorConfig

    def __init__(self, scenario: Any, host: EmulatorHost, **_: Any) -> None:
        super().__init__(scenario, host)
        drives = self.two_joints(scenario, "moteus")
        cfg = self.mcfg = self.own_config()
        self.servos = [MoteusServo(cfg, j, self._velocity_of(k))
                       for k, j in enumerate(drives.joints)]
        self.models = self.servos
        self.nodes = tuple(j.node for j in drives.joints)
        self.by_node = dict(zip(self.nodes, self.servos, strict=True))
        self.prefix = {j.node: j.can_prefix for j in drives.joints}
        self.held = False
        # replies only when asked: no cyclic frames (encoder_period stays inf)
        self._factor = [j.direction * j.gear_ratio for j in drives.joints]
        self._rng = np.random.default_rng(cfg.seed)
        self._answers: list[tuple[int, int, bool, bytes]] = []
        self.errors_sent = 0
        self.set_faults(cfg.faults, "moteus_emulator", "the servos' ids")

    def _velocity_of(self, k: int) -> Callable[[], float]:
        jd = self.scenario.drives.joints[k]
        factor = jd.direction * jd.gear_ratio
        host = self.host

        def velocity() -> float:
            return factor * float(host.plant_y[11 + k]) / _TWO_PI
        return velocity

    # -- frames in ----------------------------------------------------------------------
    def raw_handler(self) -> Callable[[can.Message, float], bool] | None:
        return self._handle

    def _handle(self, msg: can.Message, now: float) -> bool:
        if not msg.is_extended_id:
            return False
        prefix, source, dest, reply = mo.split_id(msg.arbitration_id)
        targets = self.nodes if dest == mo.BROADCAST else (dest,)
        for node in targets:
            if node in self.by_node and self.prefix[node] == prefix:
                self._take(node, source, reply, msg, now)
        return True

    def _take(self, node: int, source: int, reply: bool, msg: can.Message, now: float) -> None:
        sv = self.by_node[node]
        if self.host.silent(now) or self.fault_active("watchdog_starve", node):
            return                     # lost (a silent bench, or the host's full queue)
        command = mo.parse_torque_command(msg.data)
        if command is not None:
            self._take_command(node, sv, source, reply, msg, now, command)
            return
        try:
            subframes = mo.parse(bytes(msg.data))
        except ValueError as exc:
            log.debug("moteus %d: malformed frame %s", node, exc)
            return
        mode = None
        reads: list[tuple[int, int]] = []
        errors = b""
        for s in subframes:
            if s.kind == mo.WRITE:
                if s.register == _R.MODE:
                    mode = int(s.value)
                elif s.register in _WRITABLE:
                    sv.write(s.register, float(s.value))
                else:
                    errors += bytes((mo.WRITE_ERROR,)) + mo.varuint(s.register) \
                        + mo.varuint(UNKNOWN_REGISTER)
            elif s.kind == mo.READ:
                if s.register in _READABLE:
                    reads.append((s.register, s.resolution))
                else:
                    errors += bytes((mo.READ_ERROR,)) + mo.varuint(s.register) \
                        + mo.varuint(UNKNOWN_REGISTER)
        if mode is not None:
            sv.set_mode(mode, now)
            if mode == mo.Mode.POSITION:
                self.host.command_taken()
            self.host.maybe_release(now)
        if reply and (reads or errors) and not self.fault_active("reply_stop", node):
            self._answers.append((node, source, bool(msg.is_fd),
                                  self._reply(sv, reads) + errors))
            self.errors_sent += bool(errors)

    def _take_command(self, node: int, sv: MoteusServo, source: int, reply: bool,
                      msg: can.Message, now: float,
                      command: tuple[float, float, float]) -> None:
        """The controller's torque command with its query (the per-period frame), taken as
        :meth:`_take` takes the same subframes one by one: the writes in order, then the
        mode, then the reply to the query (:func:`can_protocol.moteus.reply_data`, the
        bytes :meth:`_reply` builds for that query)."""
        sv.torque_command(*command)
        sv.set_mode(_POSITION, now)
        self.host.command_taken()
        self.host.maybe_release(now)
        if reply and not self.fault_active("reply_stop", node):
            self._answers.append((node, source, bool(msg.is_fd),
                                  self._reply(sv, _QUERY_READS)))

    # -- replies ------------------------------------------------------------------------
    def register_value(self, sv: MoteusServo, register: int) -> float:
        """The value the servo holds in ``register`` now (physical units, motor side)."""
        if register == _R.MODE:
            return sv.mode
        if register == _R.FAULT:
            return sv.fault
        if register in (_R.POSITION, _R.VELOCITY):
            return self._estimates(sv)[register == _R.VELOCITY]
        if register == _R.TORQUE:
            return sv.torque_motor
        if register == _R.Q_CURRENT:
            return sv.torque_motor / _TORQUE_CONSTANT
        if register == _R.VOLTAGE:
            return self.mcfg.voltage_v
        if register == _R.TEMPERATURE:
            return 90.0 if sv.fault == FAULT_CODES["over_temperature"] else self.mcfg.temperature_c
        return sv.registers.get(register, 0.0)

    def _reply(self, sv: MoteusServo, reads: list[tuple[int, int]]) -> bytes:
        """Reply blocks for ``reads``: consecutive registers of one resolution share one
        (for :data:`can_protocol.moteus.QUERY`'s reads, ``reply_data``: the same bytes)."""
        if reads is _QUERY_READS or reads == _QUERY_READS:
            pos, vel = self._estimates(sv)
            return mo.reply_data(mo.State(sv.mode, pos, vel, sv.torque_motor, sv.fault))
        out = b""
        k = 0
        est = None
        while k < len(reads):
            start, res = reads[k]
            n = 1
            while k + n < len(reads) and reads[k + n] == (start + n, res) and n < 127:
                n += 1
            values = []
            for r in range(start, start + n):
                if r in (_R.POSITION, _R.VELOCITY):
                    est = est or self._estimates(sv)
                    values.append(est[r == _R.VELOCITY])
                else:
                    values.append(self.register_value(sv, r))
            out += mo.write_block(mo.REPLY, res, start, values)
            k += n
        return out

    def _estimates(self, sv: MoteusServo) -> tuple[float, float]:
        j = self.servos.index(sv)
        y = self.host.plant_y
        jd = sv.joint
        k = jd.direction * jd.gear_ratio / _TWO_PI
        counts = self.mcfg.encoder_counts
        pos = round((k * float(y[9 + j]) + jd.zero_offset_turns) * counts) / counts
        vel = k * float(y[11 + j])
        if self.mcfg.vel_noise_rev_s > 0.0:
            vel += self.mcfg.vel_noise_rev_s * float(self._rng.standard_normal())
        return pos, vel

    def _answer(self, node: int, dest: int, fd: bool, data: bytes, t: float) -> can.Message:
        fid = mo.arbitration_id(dest, node, prefix=self.prefix[node])
        return mo.message(fid, data, fd=fd or len(data) > 8, timestamp=t)

    # -- plant integration --------------------------------------------------------------
    def fine_limits(self) -> tuple[Sequence[float] | float, Sequence[float] | float, float]:
        # a servo's torque is motor side, the joint's direction * gear ratio times it
        # (MoteusServo.applied); the clamp is also the command's maximum, set per span
        return self.mcfg.torque_limit_nm, self._factor, self.mcfg.current_lag_s

    def fine_rows(self, t: float, t_end: float, rows: FineRows) -> bool:
        """The servos' rows for the compiled fine steps: each in position mode with its
        watchdog not due within the span (MoteusServo.step's test), or stopped or
        faulted (no torque); any other mode (preparing, timeout damping) takes the
        general loop."""
        if self.mcfg.current_lag_s < 0.0:
            return False
        torque, target, armed, lim = rows
        own_limit = self.mcfg.torque_limit_nm
        for j, sv in enumerate(self.servos):
            mode = sv.mode
            if mode == _POSITION:
                if not t_end < sv.watchdog_deadline - 1e-12:
                    return False
                torque[j] = sv.torque_motor
                target[j] = sv.ff_torque
                lim[j] = min(own_limit, sv.max_torque)
                armed[j] = 1.0
            elif mode in _NO_TORQUE:
                armed[j] = 0.0
            else:
                return False
        return True

    def fine_done(self, reached: list[float]) -> None:
        for j, sv in enumerate(self.servos):
            # MoteusServo.step outside position mode: no torque
            sv.torque_motor = reached[j] if sv.mode == _POSITION else 0.0

    # -- faults -------------------------------------------------------------------------
    def start_fault(self, fault: DriveFault, now: float) -> None:
        if fault.kind in FAULT_CODES:
            self.by_node[fault.node].set_fault(FAULT_CODES[fault.kind], now)

    # -- frames out ---------------------------------------------------------------------
    def before_advance(self, now: float) -> list[can.Message]:
        self.inject(now)
        out = [self._answer(node, dest, fd, data, now)
               for node, dest, fd, data in self._answers]
        self._answers.clear()
        return out

    def after_advance(self, now: float) -> None:
        self.host.maybe_release(now)

    @classmethod
    def receive_filters(cls, scenario: Any) -> list[dict[str, int]]:
        return moteus_receive_filters(scenario)
