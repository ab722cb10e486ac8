"""The bus as the operator's console sees it: a pure model fed one frame at a time.

:meth:`BusModel.feed` takes every received frame (any id, valid or not) with the wall
time it arrived; :meth:`BusModel.snapshot` returns an immutable :class:`Snapshot` of
everything the screen shows. Time: rates and ages are on the bus's own time stamps
(``msg.timestamp``); "now" on that clock is the last stamp plus the wall time since it
arrived, so a replayed trace and a lock-step run (virtual stamps) read the same as a
live bus. Command confirmation is on the wall clock of the caller. No I/O, no clock.

Bus load: the worst-case time on the bus of every frame over the window, in bits at the
nominal rate, divided by that rate: a classic frame's stuffed bits
(:func:`can_protocol.budget.classic_frame_bits`), an FD frame's duration with bit-rate
switch (:func:`can_protocol.budget.fd_frame_time_s`, data phase at ``data_bitrate``)
times the nominal rate; a 29-bit id adds its 20 more arbitration bits (unstuffed).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import can

import can_protocol as cp
from can_protocol.budget import classic_frame_bits, fd_frame_time_s
from firmware_py.config.drives import DrivesConfig
from firmware_py.monitor.drives import DriveRow, make_adapter
from firmware_py.monitor.streams import StreamRow, StreamStats

__all__ = ["BusModel", "Snapshot", "Event", "CommandStatus", "CONFIRMS", "fault_text"]

#: Controller states that confirm each operator command on the bus.
CONFIRMS: dict[str, frozenset[cp.ControllerState]] = {
    "arm": frozenset({cp.ControllerState.ARMED, cp.ControllerState.RUNNING,
                      cp.ControllerState.HOLDING}),
    "disarm": frozenset({cp.ControllerState.READY, cp.ControllerState.WAITING_FOR_SENSORS}),
    "clear": frozenset({cp.ControllerState.READY, cp.ControllerState.WAITING_FOR_SENSORS}),
    "release": frozenset({cp.ControllerState.READY, cp.ControllerState.WAITING_FOR_SENSORS}),
    "estop": frozenset({cp.ControllerState.ESTOP}),
}
_FAULTED = (cp.ControllerState.FAULT, cp.ControllerState.ESTOP)
_TIMESTAMPED = 200          # torque-command intervals kept for the loop period
_EXTENDED = 1 << 29         # keys 29-bit ids apart from 11-bit ones of the same number


@dataclass(frozen=True)
class Event:
    """One line of the history: bus time [s] and what happened."""

    t: float
    text: str
    fault: bool = False


@dataclass(frozen=True)
class CommandStatus:
    """The last operator command: sent at wall time ``sent``; ``confirmed`` is the wall
    time the bus showed the expected state (None while waiting)."""

    command: str
    sent: float
    confirmed: float | None
    state: str


@dataclass(frozen=True)
class Snapshot:
    """Everything the console shows, at bus time ``now``."""

    now: float
    frames: int
    state: str
    degraded: bool
    fault: str
    overruns: int
    controller_rejected: int
    timing: tuple[int, int, int, int] | None     # compute p50, p99, max, jitter max [us]
    period_s: float
    period_jitter_s: float
    streams: tuple[StreamRow, ...]
    other_ids: int
    drives_family: str
    drives: tuple[DriveRow, ...]
    history: tuple[Event, ...]
    faults: tuple[Event, ...]
    command: CommandStatus | None
    estimator: str
    fix: tuple[float, float, float, float] | None    # x, y [m], std [m], age on the bus [s]
    fix_velocity: tuple[float, float] | None         # from the last fixes [m/s]
    setpoint: tuple[float, float, float] | None      # vx, vy [m/s], age [s]
    busload: float
    torque_cmd: tuple[tuple[float, ...], tuple[float, ...]]
    torque_applied: tuple[tuple[float, ...], tuple[float, ...]]
    angle: tuple[tuple[float, ...], tuple[float, ...]]
    shell_rate: tuple[float, ...]
    target: tuple[float, float, float, float] | None = None   # x, y [m], speed [m/s], age [s]
    drives_layout: str = "power"    # the drive table's columns (DriveAdapter.layout)


def _name(function: cp.Function, node: int, bus: cp.BusConfig) -> str:
    base = function.name.lower()
    if function == cp.Function.ESTOP:
        return f"{base}_{'controller' if node == bus.controller else 'bench'}"
    if node in bus.motors:
        return f"{base}_{bus.motors.index(node)}"
    return base


def fault_text(reason: cp.FaultReason, detail: int) -> str:
    """The status frame's reason with its detail named: for SENSOR_STALE and E2E the
    detail is the function code of the stream concerned."""
    if reason == cp.FaultReason.NONE:
        return ""
    text = reason.name
    if reason in (cp.FaultReason.SENSOR_STALE, cp.FaultReason.E2E) and detail:
        try:
            return f"{text} ({cp.Function(detail).name})"
        except ValueError:
            pass
    return f"{text} (detail {detail})" if detail else text


class BusModel:
    """State of the bus from passively received frames.

    Parameters
    ----------
    bus : node ids and identifier layout; drives : ``[drives]`` (None: the sphere family);
    window_s : rate and bus-load window [s]; history : samples kept per plot;
    bitrate : nominal bit rate of the bus [bit/s]; data_bitrate : the data phase of CAN
    FD frames [bit/s].
    """

    def __init__(self, bus: cp.BusConfig | None = None, drives: DrivesConfig | None = None,
                 window_s: float = 1.0, history: int = 2000, bitrate: float = 1e6,
                 data_bitrate: float = 5e6) -> None:
        self.bus = bus or cp.BusConfig()
        self.window_s = window_s
        self.bitrate = bitrate
        self.data_bitrate = data_bitrate
        self._fd_bits: dict[int, int] = {}
        self.rx = cp.Receiver(self.bus)
        self.adapter = make_adapter(self.bus, drives, self)
        self._stream_of: dict[int, StreamStats] = {}
        self._split: dict[int, tuple[cp.Function, int]] = {}
        for function, node, fid in cp.id_table(self.bus):
            self._split[fid] = (function, node)
            self._stream_of[fid] = StreamStats(_name(function, node, self.bus))
        self.frames = 0
        self.other_ids = 0
        self.last_stamp = 0.0
        self.last_wall = 0.0
        self.state = "-"
        self._state_code: cp.ControllerState | None = None
        self.degraded = False
        self.fault = ""
        #: wall time the current state and fault reason first arrived
        self.state_wall = math.nan
        self.overruns = 0
        self.controller_rejected = 0
        self.timing: tuple[int, int, int, int] | None = None
        self.history: deque[Event] = deque(maxlen=200)
        self.faults: deque[Event] = deque(maxlen=50)
        self.command: CommandStatus | None = None
        self.imu_status = 0
        self.fix: cp.PositionFix | None = None
        self._fixes: deque[tuple[float, float, float]] = deque(maxlen=64)
        self.setpoint: tuple[float, float, float] | None = None
        self.target: tuple[float, float, float, float] | None = None
        self._bits: deque[tuple[float, int]] = deque()
        self._bits_sum = 0
        self._torque_t: deque[float] = deque(maxlen=_TIMESTAMPED)
        self.torque_cmd = (deque(maxlen=history), deque(maxlen=history))
        self.applied = (deque(maxlen=history), deque(maxlen=history))
        self.angle = (deque(maxlen=history), deque(maxlen=history))
        self.shell_rate: deque[float] = deque(maxlen=history)

    # -- the adapter's sink -------------------------------------------------------------
    def joint_angle(self, joint: int, angle_rad: float, t: float) -> None:
        self.angle[joint].append(angle_rad)

    def torque_applied(self, joint: int, torque_nm: float, t: float) -> None:
        self.applied[joint].append(torque_nm)

    def torque_commanded(self, joint: int, torque_nm: float, t: float) -> None:
        """A joint torque the controller sent; joint 0's stamps give the loop period."""
        self.torque_cmd[joint].append(torque_nm)
        if joint == 0:
            self._torque_t.append(t)

    def event(self, t: float, text: str, fault: bool = False) -> None:
        ev = Event(t, text, fault)
        self.history.append(ev)
        if fault:
            self.faults.append(ev)

    # -- frames in ----------------------------------------------------------------------
    def feed(self, msg: can.Message, wall: float) -> None:
        """One received frame, arrived at wall time ``wall`` [s]."""
        t = msg.timestamp
        self.frames += 1
        self.last_stamp, self.last_wall = t, wall
        if not msg.is_error_frame and not msg.is_remote_frame:
            bits = self._bits_of(msg)
            self._bits.append((t, bits))
            self._bits_sum += bits
            lo = t - self.window_s
            while self._bits and self._bits[0][0] < lo:
                self._bits_sum -= self._bits.popleft()[1]
        fid = msg.arbitration_id
        if fid in self.adapter.raw_ids and msg.is_extended_id == self.adapter.raw_extended:
            key = fid | _EXTENDED if msg.is_extended_id else fid
            raw = self._stream_of.get(key)
            if raw is None:
                raw = self._stream_of[key] = StreamStats(self.adapter.stream_name(fid))
            if not msg.is_remote_frame:
                raw.accept(t)
            self.adapter.on_raw(msg, t)
            return
        if msg.is_extended_id:        # the contract's ids are 11-bit
            self.other_ids += 1
            return
        stream = self._stream_of.get(fid)
        try:
            frame = self.rx.decode(msg)
        except cp.FrameRejected as exc:
            if stream is None:
                self.other_ids += 1
            else:
                stream.reject(t, exc.reason.value)
            return
        stream.accept(t)
        self._handle(frame, t, wall)

    def _bits_of(self, msg: can.Message) -> int:
        n = len(msg.data)
        if msg.is_fd:
            bits = self._fd_bits.get(n)
            if bits is None:
                bits = self._fd_bits[n] = round(
                    fd_frame_time_s(n, self.bitrate, self.data_bitrate) * self.bitrate)
        else:
            bits = classic_frame_bits(min(n, 8))
        return bits + 20 if msg.is_extended_id else bits

    def _handle(self, frame: cp.Frame, t: float, wall: float) -> None:
        kind = type(frame)
        if kind is cp.TorqueCmd:
            self.torque_commanded(self.bus.motors.index(frame.node), frame.torque_nm, t)
        elif kind is cp.ImuGyro:
            self.imu_status = frame.status
            self.shell_rate.append(math.sqrt(frame.wx * frame.wx + frame.wy * frame.wy
                                             + frame.wz * frame.wz))
        elif kind is cp.ControllerStatus:
            self._status(frame, t, wall)
        elif kind is cp.ControllerTiming:
            self.timing = (frame.compute_p50_us, frame.compute_p99_us, frame.compute_max_us,
                           frame.jitter_max_us)
        elif kind is cp.EStop:
            who = "controller" if frame.node == self.bus.controller else f"node {frame.node}"
            self.event(t, f"E-stop frame from {who}: {frame.reason.name}", fault=True)
        elif kind is cp.PositionFix:
            self.fix = frame
            self._fixes.append((t, frame.x_m, frame.y_m))
        elif kind is cp.Setpoint:
            self.setpoint = (frame.vx, frame.vy, t)
        elif kind is cp.TargetPoint:
            self.target = (frame.x_m, frame.y_m, frame.speed, t)
        elif kind is cp.ArmCmd and frame.node == self.bus.controller:
            self.event(t, f"command on the bus: {frame.command.name}")
        else:
            self.adapter.on_frame(frame, t)

    def _status(self, frame: cp.ControllerStatus, t: float, wall: float) -> None:
        state = frame.state
        fault = fault_text(frame.fault_reason, frame.fault_detail)
        if state != self._state_code or fault != self.fault:
            faulted = state in _FAULTED
            text = f"controller {state.name}" + (f": {fault}" if fault else "")
            self.event(t, text, fault=faulted)
            self.state_wall = wall
        if bool(frame.degraded) != self.degraded:
            self.event(t, "position estimate " + ("degraded (no fixes)" if frame.degraded
                                                  else "fused again"))
        self._state_code, self.state = state, state.name
        self.fault, self.degraded = fault, bool(frame.degraded)
        self.overruns, self.controller_rejected = frame.overruns, frame.frames_rejected
        cmd = self.command
        if cmd is not None and cmd.confirmed is None and state in CONFIRMS[cmd.command]:
            self.command = CommandStatus(cmd.command, cmd.sent, wall, state.name)
            self.event(t, f"{cmd.command} confirmed: {state.name} "
                          f"({(wall - cmd.sent) * 1e3:.0f} ms after sending)")

    def command_sent(self, command: str, wall: float) -> None:
        """The console sent ``command`` (a key of :data:`CONFIRMS`) at wall time ``wall``."""
        if command not in CONFIRMS:
            raise ValueError(f"command {command!r} is not one of {sorted(CONFIRMS)}")
        self.command = CommandStatus(command, wall, None, self.state)
        self.event(self.now(wall), f"sent {command}")

    # -- the screen's view --------------------------------------------------------------
    def now(self, wall: float) -> float:
        """Bus time at wall time ``wall``."""
        return self.last_stamp + max(wall - self.last_wall, 0.0) if self.frames else 0.0

    def _period(self) -> tuple[float, float]:
        ts = self._torque_t
        if len(ts) < 3:
            return math.nan, math.nan
        dts = [b - a for a, b in zip(list(ts)[:-1], list(ts)[1:], strict=True)]
        mean = sum(dts) / len(dts)
        return mean, max(abs(d - mean) for d in dts)

    def _estimator(self, now: float) -> str:
        if self._state_code is None:
            return "no controller status"
        reason = self.fault.split(" ")[0]
        if reason in ("ESTIMATOR_NONFINITE", "SINGULARITY"):
            return f"fault: {self.fault}"
        parts = []
        if self.imu_status:
            parts.append(f"IMU flags 0x{self.imu_status:X}")
        if self.degraded:
            parts.append("degraded: dead reckoning (no position fixes)")
        return "; ".join(parts) if parts else "ok"

    def _fix_velocity(self) -> tuple[float, float] | None:
        if len(self._fixes) < 2:
            return None
        (t0, x0, y0), (t1, x1, y1) = self._fixes[0], self._fixes[-1]
        return ((x1 - x0) / (t1 - t0), (y1 - y0) / (t1 - t0)) if t1 > t0 else None

    def snapshot(self, wall: float) -> Snapshot:
        """The state at wall time ``wall``."""
        now = self.now(wall)
        period, jitter = self._period()
        fix = None
        if self.fix is not None:
            fix = (self.fix.x_m, self.fix.y_m, cp.fix_std_m(self.fix.quality),
                   now - self._fixes[-1][0])
        sp = None
        if self.setpoint is not None:
            sp = (self.setpoint[0], self.setpoint[1], now - self.setpoint[2])
        bits = sum(b for ts, b in self._bits if ts >= now - self.window_s) \
            if self._bits and self._bits[0][0] < now - self.window_s else self._bits_sum
        return Snapshot(
            now=now, frames=self.frames, state=self.state, degraded=self.degraded,
            fault=self.fault, overruns=self.overruns,
            controller_rejected=self.controller_rejected, timing=self.timing,
            period_s=period, period_jitter_s=jitter,
            streams=tuple(s.row(now, self.window_s) for s in self._stream_of.values()
                          if s.frames or s.rejected),
            other_ids=self.other_ids, drives_family=self.adapter.family,
            drives_layout=self.adapter.layout,
            drives=tuple(self.adapter.rows(now)), history=tuple(self.history),
            faults=tuple(self.faults), command=self.command,
            estimator=self._estimator(now), fix=fix, fix_velocity=self._fix_velocity(),
            setpoint=sp, busload=bits / (self.bitrate * self.window_s),
            torque_cmd=(tuple(self.torque_cmd[0]), tuple(self.torque_cmd[1])),
            torque_applied=(tuple(self.applied[0]), tuple(self.applied[1])),
            angle=(tuple(self.angle[0]), tuple(self.angle[1])),
            shell_rate=tuple(self.shell_rate),
            target=None if self.target is None else (*self.target[:3], now - self.target[3]))
