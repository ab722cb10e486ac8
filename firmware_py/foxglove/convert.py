"""One bus frame in, the messages of every Foxglove channel it feeds out.

:class:`BusChannels` is pure (no I/O, no clock: times are the frames' own stamps) and
stateful as a receiving node is: it checks every frame of the contract with the
project's receiver (:class:`can_protocol.Receiver`: DLC, E2E CRC, alive counter, range),
so each decoded message carries its integrity status, and it remembers the controller's
state to log its changes. Drive families' frames (ODrive CANSimple, moteus) go through
the console's drive adapters (:mod:`firmware_py.monitor.drives`), which give the joint
angles and torques of any family; ODrive frames are decoded with the CANSimple DBC
rendered for the configured nodes, moteus replies with the project's moteus codec.

The same converter feeds the MCAP exporter (``hil-bench trace export``) and the live
bridge (``firmware-py bridge``), so a layout made for one works on the other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol

import can
import cantools
from foxglove.messages import Log, LogLevel

import can_protocol as cp
from can_protocol import families
from can_protocol.dbc import layouts
from firmware_py.config.drives import DrivesConfig
from firmware_py.foxglove import schema as sc
from firmware_py.foxglove import topics as tp
from firmware_py.foxglove.rows import RawRows, decoded_row
from firmware_py.foxglove.scene import (
    Geometry,
    fix_entity,
    pendulum_transform,
    robot_entities,
    scene,
    stamp,
)
from firmware_py.monitor.drives import make_adapter
from firmware_py.monitor.model import fault_text

__all__ = ["Out", "ChannelSpec", "DriveChannels", "BusChannels", "WELL_KNOWN", "ns",
           "decoded_frame", "finite_or_none"]

#: the Foxglove well-known schemas written here, by topic
WELL_KNOWN: dict[str, str] = {tp.LOG: "foxglove.Log", tp.TF: "foxglove.FrameTransform",
                              tp.ROBOT: "foxglove.SceneUpdate",
                              tp.PATHS: "foxglove.SceneUpdate",
                              tp.FIXES: "foxglove.SceneUpdate"}
_FAULTED = (cp.ControllerState.FAULT, cp.ControllerState.ESTOP)
_DIRECTION = {True: "rx", False: "tx"}
_FIXES_KEPT = 2000          # fix entities replaced round robin: the scene stays bounded
_REJECT_LOG_S = 1.0         # at most one rejection log line per stream and second
_new = tuple.__new__        # an Out without NamedTuple's keyword handling, per frame


class Out(NamedTuple):
    """One message for one channel, at ``log_time`` [ns on the bus clock]."""

    topic: str
    message: Any            # a dict (JSON channels) or a foxglove.messages object
    log_time: int


@dataclass(frozen=True)
class ChannelSpec:
    """A channel: JSON with its schema, or one of Foxglove's well-known schemas."""

    topic: str
    schema_name: str
    schema: dict[str, Any] | None = None     # None: a well-known schema (protobuf)


def ns(t: float) -> int:
    """Bus time [s] as a log time [ns] (negative clamps to 0)."""
    return max(int(round(t * 1e9)), 0)


class DriveChannels(Protocol):
    """A drive family's own channels (the target a panel names in
    :attr:`firmware_py.monitor.drives.DriveAdapter.foxglove`, built with the panel)."""

    def specs(self) -> dict[str, ChannelSpec]:
        """The family's channels by topic."""

    def rows(self, msg: can.Message, t: float) -> list[Out]:
        """The messages of one of the family's raw frames at bus time ``t`` [s]."""


def _log(t: float, level: LogLevel, name: str, text: str) -> Out:
    return Out(tp.LOG, Log(timestamp=stamp(t), level=level, message=text, name=name,
                           file="", line=0), ns(t))


class BusChannels:
    """Frames to channel messages (see the module docstring).

    Parameters
    ----------
    bus : node ids (None: the defaults); drives : the ``[drives]`` table (None: the
    contract's own motor controllers); geometry : sizes of the drawn robot;
    truth : also draw the true robot (frames ``shell_true``/``pendulum_true``);
    scene_period_s : how often the robot's primitives are sent again (a player that
    seeks finds them).
    """

    def __init__(self, bus: cp.BusConfig | None = None, drives: DrivesConfig | None = None,
                 geometry: Geometry | None = None, *, truth: bool = False,
                 scene_period_s: float = 1.0) -> None:
        self.bus = bus or cp.BusConfig()
        self.geometry = geometry or Geometry()
        self.truth = truth
        self.scene_period_s = scene_period_s
        self.rx = cp.Receiver(self.bus)
        self.adapter = make_adapter(self.bus, drives, self)
        self._pending: list[Out] = []
        self._raw = RawRows()
        self._lt = 0            # the log time of the frame being fed
        self._messages = self._contract_messages()
        target = self.adapter.foxglove
        self._drive_channels: DriveChannels | None = (
            families.resolve(target)(self.adapter) if target is not None else None)
        self.specs: dict[str, ChannelSpec] = self._specs()
        self._q = [math.nan, math.nan]
        self._tau_cmd = [math.nan, math.nan]
        self._tau_applied = [math.nan, math.nan]
        self._state: tuple[Any, str, bool] | None = None
        self._motor: dict[int, tuple[Any, Any]] = {}
        self._rejected_at: dict[tuple[int, str], float] = {}
        self._fixes = 0
        self._next_scene = -math.inf
        self._handlers = self._dispatch()
        self._on_frame = self.adapter.on_frame
        self._raw_ids, self._raw_extended = self.adapter.raw_ids, self.adapter.raw_extended
        # per id of the contract: the receiver's accepting decoder, the handler of its
        # frames, the topic and row formatter of its DBC message (None: not in the DBC)
        self._routes = {
            fid: (decode, handler, *(self._messages[fid][1:] if fid in self._messages
                                     else (None, None)))
            for fid, (decode, handler) in self.rx.routes(
                lambda kind: self._handlers.get(kind, self._on_frame)).items()}

    # -- channels ----------------------------------------------------------------------
    def _contract_messages(self) -> dict[int, tuple[cantools.database.can.Message, str, Any]]:
        """Per id on this bus: the DBC message, its topic and its row formatter
        (:func:`~firmware_py.foxglove.rows.decoded_row`, None: cantools)."""
        db = cp.load_database()
        # the DBC's ids are those of the default node ids; a configured bus renumbers
        # them: key each message by the id it has on this bus
        by_id = {m.frame_id: m for m in db.messages}
        default = {fid: (f, n) for f, n, fid in cp.id_table(cp.BusConfig())}
        out = {}
        here = {(f, n): fid for f, n, fid in cp.id_table(self.bus)}
        roles = _roles(cp.BusConfig(), self.bus)
        layout = layouts()
        for fid, message in by_id.items():
            key = default.get(fid)
            target = here.get((key[0], roles.get(key[1], key[1]))) if key else None
            row = decoded_row(message, layout[key[0]]) if key else None
            out[target if target is not None else fid] = (message, tp.message_topic(message.name),
                                                          row)
        return out

    def _specs(self) -> dict[str, ChannelSpec]:
        specs = {topic: ChannelSpec(topic, name) for topic, name in WELL_KNOWN.items()}
        for topic, schema in sc.JSON_SCHEMAS.items():
            specs[topic] = ChannelSpec(topic, schema["title"], schema)
        for message, topic, _row in self._messages.values():
            specs[topic] = ChannelSpec(topic, sc.schema_name(message.name),
                                       sc.dbc_message_schema(message))
        if self._drive_channels is not None:
            specs.update(self._drive_channels.specs())
        return specs

    # -- the drive adapter's sink (JointSink) -----------------------------------------
    def joint_angle(self, joint: int, angle_rad: float, t: float) -> None:
        self._q[joint] = angle_rad
        if joint == 1:      # once per period, when both angles are new
            self._joints(t)
            self._pending.append(Out(tp.TF, pendulum_transform(
                t, tp.SHELL, tp.PENDULUM, self._q[0], self._q[1]), ns(t)))

    def torque_applied(self, joint: int, torque_nm: float, t: float) -> None:
        self._tau_applied[joint] = torque_nm

    def torque_commanded(self, joint: int, torque_nm: float, t: float) -> None:
        self._tau_cmd[joint] = torque_nm

    def event(self, t: float, text: str, fault: bool = False) -> None:
        if not self.adapter.logs_events:
            return      # the contract's motor controllers are logged from MotorStatus here
        faulted = fault or any(w in text for w in ("FAULT", "ERROR", "ESTOP", "TIMEOUT"))
        self._pending.append(_log(t, LogLevel.Error if faulted else LogLevel.Info, "drives",
                                  text))

    def _joints(self, t: float) -> None:
        q, c, a = self._q, self._tau_cmd, self._tau_applied
        num = finite_or_none
        self._pending.append(Out(tp.JOINTS, {
            "t": t, "q1": num(q[0]), "q2": num(q[1]), "tau_cmd1": num(c[0]),
            "tau_cmd2": num(c[1]), "tau_applied1": num(a[0]), "tau_applied2": num(a[1])},
            ns(t)))

    # -- frames in ---------------------------------------------------------------------
    def feed(self, msg: can.Message) -> list[Out]:
        """The messages of every channel that ``msg`` feeds (the raw channel always)."""
        t = msg.timestamp
        lt = self._lt = ns(t)
        out = self._pending = [_new(Out, (tp.RAW, self._raw(msg), lt))]
        if t >= self._next_scene:
            self._next_scene = t + self.scene_period_s
            out.append(Out(tp.ROBOT, self._robot_scene(t), lt))
        if msg.is_error_frame:
            out.append(_log(t, LogLevel.Warning, "bus", "error frame"))
            return out
        fid = msg.arbitration_id
        if fid in self._raw_ids and msg.is_extended_id == self._raw_extended:
            self._drive_frame(msg, t)
            self.adapter.on_raw(msg, t)
        elif not msg.is_extended_id and not msg.is_remote_frame:
            route = self._routes.get(fid)
            frame = route[0](msg) if route is not None else None
            if frame is None:       # not accepted at once: the receiver's full path
                self._contract_frame(msg, t)
                return out
            _, handler, topic, row = route
            if row is not None:
                out.append(_new(Out, (topic, row(t, msg.data, frame, msg.is_rx), lt)))
            elif topic is not None:
                out.append(Out(topic, decoded_frame(self._messages[fid][0], msg, t, "ok"), lt))
            handler(frame, t)
        return out

    def _robot_scene(self, t: float) -> Any:
        entities = robot_entities(t, self.geometry, tp.SHELL, tp.PENDULUM, "")
        if self.truth:
            entities += robot_entities(t, self.geometry, tp.SHELL_TRUE, tp.PENDULUM_TRUE,
                                       "true_", alpha=0.15)
        return scene(entities)

    def _contract_frame(self, msg: can.Message, t: float) -> None:
        entry = self._messages.get(msg.arbitration_id)
        try:
            frame = self.rx.decode(msg)
        except cp.FrameRejected as exc:
            integrity = exc.reason.value
            self._rejected(msg.arbitration_id, integrity, t, entry)
            if entry is not None:
                self._pending.append(Out(entry[1], decoded_frame(entry[0], msg, t, integrity),
                                         self._lt))
            return
        if entry is not None:
            message, topic, row = entry
            self._pending.append(_new(Out, (topic, row(t, msg.data, frame, msg.is_rx) if row
                                            else decoded_frame(message, msg, t, "ok"), self._lt)))
        self._handlers.get(type(frame), self._on_frame)(frame, t)

    def _rejected(self, fid: int, reason: str, t: float, entry: Any) -> None:
        if entry is None and reason == cp.RejectReason.UNKNOWN_ID.value:
            return      # another device's frame: on the raw channel only
        key = (fid, reason)
        if t - self._rejected_at.get(key, -math.inf) < _REJECT_LOG_S:
            return
        self._rejected_at[key] = t
        name = entry[0].name if entry else f"0x{fid:03X}"
        self._pending.append(_log(t, LogLevel.Warning, "receiver",
                                  f"{name} rejected: {reason}"))

    def _dispatch(self) -> dict[type, Any]:
        """Frame type -> what its accepted frames feed (other types: the drive adapter)."""
        motor = {node: j for j, node in enumerate(self.bus.motors)}

        def torque(frame: cp.TorqueCmd, t: float) -> None:
            self._tau_cmd[motor[frame.node]] = frame.torque_nm

        def motor_status(frame: cp.MotorStatus, t: float) -> None:
            self._motor_status(frame, t)
            self.adapter.on_frame(frame, t)

        return {cp.TorqueCmd: torque, cp.ControllerStatus: self._status,
                cp.EStop: self._estop, cp.ArmCmd: self._arm, cp.PositionFix: self._fix,
                cp.MotorStatus: motor_status}

    def _estop(self, frame: cp.EStop, t: float) -> None:
        who = "controller" if frame.node == self.bus.controller else f"node {frame.node}"
        self._pending.append(_log(t, LogLevel.Error, "bus",
                                  f"E-stop from {who}: {frame.reason.name}"))

    def _arm(self, frame: cp.ArmCmd, t: float) -> None:
        target = "the controller" if frame.node == self.bus.controller else f"node {frame.node}"
        self._pending.append(_log(t, LogLevel.Info, "operator",
                                  f"{frame.command.name} to {target}"))

    def _fix(self, frame: cp.PositionFix, t: float) -> None:
        n, self._fixes = self._fixes, self._fixes + 1
        self._pending.append(Out(tp.FIXES, scene([fix_entity(
            t, n % _FIXES_KEPT, frame.x_m, frame.y_m, cp.fix_std_m(frame.quality))]), ns(t)))

    def _status(self, frame: cp.ControllerStatus, t: float) -> None:
        fault = fault_text(frame.fault_reason, frame.fault_detail)
        now = (frame.state, fault, bool(frame.degraded))
        self._pending.append(Out(tp.CONTROLLER, {
            "t": t, "state": frame.state.name, "state_code": int(frame.state),
            "running": frame.state == cp.ControllerState.RUNNING, "fault": fault,
            "degraded": bool(frame.degraded), "overruns": int(frame.overruns),
            "frames_rejected": int(frame.frames_rejected)}, ns(t)))
        before, self._state = self._state, now
        if before is None or before[:2] != now[:2]:
            level = LogLevel.Error if frame.state in _FAULTED else LogLevel.Info
            text = f"controller {frame.state.name}" + (f": {fault}" if fault else "")
            self._pending.append(_log(t, level, "controller", text))
        if before is not None and before[2] != now[2]:
            self._pending.append(_log(t, LogLevel.Warning if now[2] else LogLevel.Info,
                                      "estimator", "position estimate degraded (no fixes)"
                                      if now[2] else "position estimate fused again"))

    def _motor_status(self, frame: cp.MotorStatus, t: float) -> None:
        now = (frame.state, frame.fault)
        before = self._motor.get(frame.node)
        self._motor[frame.node] = now
        if before is None or before != now:
            faulted = frame.state in (cp.MotorState.FAULT, cp.MotorState.ESTOP)
            text = f"motor node {frame.node} {frame.state.name}" + (
                f": {frame.fault.name}" if frame.fault != cp.MotorFault.NONE else "")
            self._pending.append(_log(t, LogLevel.Error if faulted else LogLevel.Info,
                                      "motors", text))

    def _drive_frame(self, msg: can.Message, t: float) -> None:
        if msg.is_remote_frame or self._drive_channels is None:
            return
        self._pending.extend(self._drive_channels.rows(msg, t))


def _roles(default: cp.BusConfig, bus: cp.BusConfig) -> dict[int, int]:
    """Default node id -> this bus's node id of the same role."""
    pairs = [(default.controller, bus.controller), (default.imu, bus.imu),
             (default.bench, bus.bench), (default.localizer, bus.localizer)]
    return dict(pairs + list(zip(default.motors, bus.motors, strict=True)))


def finite_or_none(value: float) -> float | None:
    """JSON has no NaN: a value not known yet is null."""
    return float(value) if math.isfinite(value) else None


def decoded_frame(message: cantools.database.can.Message, msg: can.Message, t: float,
                  integrity: str) -> dict[str, Any]:
    """The row of ``msg`` decoded as DBC ``message`` (values, choice names, integrity)."""
    row: dict[str, Any] = {"t": t, "integrity": integrity, "accepted": integrity == "ok",
                           "direction": _DIRECTION[msg.is_rx]}
    try:
        values = message.decode(bytes(msg.data), decode_choices=False, scaling=True)
    except Exception as exc:  # noqa: BLE001 - cantools raises several types for odd frames
        row["decode_error"] = f"{type(exc).__name__}: {exc}"[:200]
        return row
    for sig in message.signals:
        value = values.get(sig.name)
        if value is None:
            continue
        row[sig.name] = float(value)
        if sig.choices:
            name = sig.choices.get(int(value))
            row[f"{sig.name}_name"] = str(name) if name is not None else str(int(value))
    return row
