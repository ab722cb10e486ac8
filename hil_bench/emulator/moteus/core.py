"""The emulated robot with two moteus servos on CAN FD instead of sphere-contract drives.

Same plant, IMU, lock-step and operator as :class:`hil_bench.emulator.core.EmulatorCore`
(a subclass: only the drives and their frames differ). On the bus it answers as a moteus
does (docs/drives.md, DRIVES.md §2-3): 29-bit ids ``prefix << 16 | source << 8 | 0x8000 *
reply | destination`` (destination 0x7F is every servo), the register subframes of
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

import dataclasses
import logging
import math

import can
import numpy as np

import can_protocol as cp
import can_protocol.moteus as mo
from firmware_py.config.typed import ConfigError
from hil_bench.emulator.core import EmulatorCore
from hil_bench.emulator.moteus.config import FAULT_CODES, MoteusEmulatorConfig
from hil_bench.emulator.moteus.servo import MoteusServo

__all__ = ["MoteusEmulatorCore", "moteus_receive_filters"]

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


def moteus_receive_filters(scenario) -> list[dict[str, int]]:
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


class MoteusEmulatorCore(EmulatorCore):
    """The emulated robot, its drives two moteus servos (``[drives]`` as wired,
    ``[moteus_emulator]`` as configured on the servos)."""

    def __init__(self, scenario, **kwargs) -> None:
        drives = getattr(scenario, "drives", None)
        if drives is None or drives.kind != "moteus" or len(drives.joints) != 2:
            raise ConfigError("drives: the moteus emulator needs [drives] kind = \"moteus\" "
                              "with two [[drives.joints]]")
        super().__init__(scenario, **kwargs)
        self.mcfg: MoteusEmulatorConfig = (getattr(scenario, "moteus_emulator", None)
                                           or MoteusEmulatorConfig())
        cfg = self.mcfg
        self.servos = [MoteusServo(cfg, j, self._velocity_of(k))
                       for k, j in enumerate(drives.joints)]
        self.drives = self.servos                     # the plant integration's drives
        self.nodes = tuple(j.node for j in drives.joints)
        self.by_node = dict(zip(self.nodes, self.servos, strict=True))
        self.prefix = {j.node: j.can_prefix for j in drives.joints}
        self._held = False
        self.enc_period = math.inf                    # replies only when asked
        self.motors_cfg = dataclasses.replace(self.motors_cfg, status_period_s=1e9)
        # the compiled fine steps (EmulatorCore._fine_steps): a servo's torque is motor
        # side, the joint's direction * gear ratio times it (MoteusServo.applied)
        self._fs_drv[4] = [j.direction * j.gear_ratio for j in drives.joints]
        self._fs_par[1] = cfg.current_lag_s
        self._rng = np.random.default_rng(cfg.seed)
        self._answers: list[tuple[int, int, bool, bytes]] = []
        self._applied: set[int] = set()
        self.injected_at: dict[int, float] = {}
        self.errors_sent = 0
        for f in cfg.faults:
            if f.node not in self.by_node:
                raise ConfigError(f"moteus_emulator.faults: node {f.node} is none of the "
                                  f"servos' ids {list(self.nodes)}")

    def _velocity_of(self, k: int):
        def velocity() -> float:
            jd = self.scenario.drives.joints[k]
            return jd.direction * jd.gear_ratio * float(self.plant.y[11 + k]) / _TWO_PI
        return velocity

    # -- frames in ----------------------------------------------------------------------
    def handle(self, msg: can.Message, now: float) -> None:
        if not msg.is_extended_id:
            super().handle(msg, now)
            return
        prefix, source, dest, reply = mo.split_id(msg.arbitration_id)
        targets = self.nodes if dest == mo.BROADCAST else (dest,)
        for node in targets:
            if node in self.by_node and self.prefix[node] == prefix:
                self._take(node, source, reply, msg, now)

    def _take(self, node: int, source: int, reply: bool, msg: can.Message, now: float) -> None:
        sv = self.by_node[node]
        if self.faults.silent(now) or self._active("watchdog_starve", node):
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
                self.commands += 1
            self._maybe_release(now)
        if reply and (reads or errors) and not self._active("reply_stop", node):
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
        self.commands += 1
        self._maybe_release(now)
        if reply and not self._active("reply_stop", node):
            self._answers.append((node, source, bool(msg.is_fd),
                                  self._reply(sv, _QUERY_READS)))

    # the contract's motor frames are not the moteus' language
    def _take_torque(self, value: cp.TorqueCmd, now: float) -> None:
        return None

    def _take_arm(self, value: cp.ArmCmd, now: float) -> None:
        return None

    def _take_estop(self, value: cp.EStop, now: float) -> None:
        return None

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
        y = self.plant.y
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
    def _fine_rows(self, t: float, t_end: float) -> bool:
        """The servos' rows for the compiled fine steps: each in position mode with its
        watchdog not due within the span (MoteusServo.step's test), or stopped or
        faulted (no torque); any other mode (preparing, timeout damping) and a slipping
        plant take the general loop."""
        if self.plant.slips or self.mcfg.current_lag_s < 0.0:
            return False
        torque, target, armed, lim = self._fs_rows[:4]
        own_limit = self.mcfg.torque_limit_nm
        for j, sv in enumerate(self.servos):
            mode = sv.mode
            if mode == _POSITION:
                if not t_end < sv._last_feed + sv.timeout - 1e-12:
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

    def _fine_done(self) -> None:
        reached = self._fs_drv[0].tolist()
        for j, sv in enumerate(self.servos):
            # MoteusServo.step outside position mode: no torque
            sv.torque_motor = reached[j] if sv.mode == _POSITION else 0.0

    # -- faults -------------------------------------------------------------------------
    def _active(self, kind: str, node: int) -> bool:
        if self.t_release is None or not self.mcfg.faults:
            return False
        t = self.t - self.t_release
        return any(f.kind == kind and f.node == node and f.active(t) for f in self.mcfg.faults)

    def _inject(self, now: float) -> None:
        if self.t_release is None:
            return
        t = now - self.t_release
        for k, f in enumerate(self.mcfg.faults):
            if k in self._applied or not f.start_s <= t + 1e-9:
                continue
            self._applied.add(k)
            self.injected_at[f.node] = now
            if f.kind in FAULT_CODES:
                self.by_node[f.node].set_fault(FAULT_CODES[f.kind], now)
            log.info("injected %s on moteus %d at plant time %.4f s", f.kind, f.node, t)

    # -- frames out ---------------------------------------------------------------------
    def advance(self, now: float) -> list[can.Message]:
        self._inject(now)
        out = [self._answer(node, dest, fd, data, now)
               for node, dest, fd, data in self._answers]
        self._answers.clear()
        out += super().advance(now)
        self._maybe_release(now)
        return out

    def _encoder_frames(self, t: float, out: list[can.Message]) -> None:
        return None

    def _status_frames(self, t: float, out: list[can.Message]) -> None:
        return None
