"""Replay a recorded run into a fresh controller core and compare what it sends.

The controller core (``firmware_py.runtime.core.ControllerCore``) is pure and
deterministic: the same frames at the same times in give bit-identical frames out.
So feeding a fresh core the frames the recorded controller received, at the times
it received them, must reproduce the torque commands it sent.  Any difference is a
change of code, configuration or gains, or (for real-time runs) of timing.

Two ways to drive the core, chosen from the trace (``mode="auto"``):

``lockstep``
    The trace has the bench's ``Step`` frames.  Every input goes through the
    controller's own lock-step logic (``firmware_py.runtime.lockstep.LockstepServer``):
    frames are kept until a step frame (k, t_k) arrives, then all of them and the
    step frame are handled at the virtual time t_k and the core ticks at t_k.
    Timestamps in the file do not matter: the result is bit-exact if nothing changed.
``realtime``
    No step frames.  Frames are handled at their recorded timestamps, and the core
    ticks at the timestamp of each recorded frame of the first compared message
    (the torque command of joint 1), the best estimate of the recorded tick time
    the file holds.  Frames received inside a period are not timed exactly, so
    small differences are expected; the report says where they start.

Which frames are inputs and outputs comes from the DBC: frames whose message is
sent by the controller node are outputs and are not fed back (a controller does
not receive its own frames); every other frame is an input, as it was on the bus.
Produced and recorded frames of each compared message are paired in order.  A drive
family with its own framing (ODrive CANSimple, moteus) names its command frames
(``DriveFamily.command_frames``); those are outputs too and are compared byte for byte
(:func:`family_command_frames`).

The minimal core contract used here is :class:`CoreLike`.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import can
import cantools
import numpy as np

from firmware_py.runtime.lockstep import LockstepServer
from hil_bench.trace.decode import load_dbc
from hil_bench.trace.frames import FLAG_ERROR, FLAG_EXTENDED, FLAG_REMOTE, Trace
from hil_bench.trace.replay_result import (
    Divergence,
    FrameSide,
    ReplayResult,
    frame_side,
    signals_equal,
    track_diff,
)

__all__ = ["CoreLike", "FrameSide", "Divergence", "ReplayResult", "replay_into_controller",
           "DEFAULT_COMPARE", "family_command_frames"]

#: Messages compared by default: the torque commands to the two motor controllers.
DEFAULT_COMPARE: tuple[str, ...] = ("TorqueCmd_M0", "TorqueCmd_M1")
#: added to a 29-bit id in the tables below: an 11-bit and a 29-bit id of the same number
#: are different frames
_EXT = 1 << 29


@dataclass(frozen=True)
class _RawMessage:
    """A compared frame outside the DBC (a drive family's own framing), by id."""

    name: str
    frame_id: int


def family_command_frames(config: Any) -> tuple[Any, ...]:
    """The command frames of the drive family of a controller ``config`` (its
    ``[drives]``; none for the native family, whose commands are DBC messages)."""
    from firmware_py.config.drives import DrivesConfig
    from firmware_py.drives import family_class

    drives = getattr(config, "drives", None) or DrivesConfig()
    return tuple(family_class(drives.kind).command_frames(drives))


def _raw_table(raw: Mapping[str, int] | Iterable[Any] | None) -> dict[int, _RawMessage]:
    """Keyed ids (29-bit ids offset by ``_EXT``) -> compared raw frame: from a mapping
    name -> 29-bit id, or from ``CommandFrame`` s (name, arbitration_id, extended)."""
    if raw is None:
        return {}
    if isinstance(raw, Mapping):
        return {arb | _EXT: _RawMessage(name, arb) for name, arb in raw.items()}
    return {(f.arbitration_id | _EXT if f.extended else f.arbitration_id):
            _RawMessage(f.name, f.arbitration_id) for f in raw}


class CoreLike(Protocol):
    """What replay needs of a controller core (the runtime's ControllerCore has it).

    ``step_of(msg) -> (k, t_k) | None`` is optional; without it the ``Step``
    message of the DBC (``VirtualTime`` in microseconds) is decoded here.
    """

    state: str
    fault_reason: str | None

    def handle(self, msg: can.Message, now: float) -> None: ...

    def tick(self, now: float) -> list[can.Message]: ...


class _Pairing:
    """FIFO pairing of produced and recorded frames of one compared message."""

    def __init__(self) -> None:
        self.produced: deque[tuple[can.Message, float, int | None, str, str | None]] = deque()
        self.recorded: deque[tuple[int, int]] = deque()  # (trace row, ordinal)
        self.count = 0


class _WithStepOf:
    """The core as the lock-step shell sees it, ``step_of`` supplied if it has none."""

    def __init__(self, core: CoreLike, step_of: Callable[[can.Message],
                                                         tuple[int, float] | None]) -> None:
        self._core = core
        self._step_of = step_of
        self.last_step: tuple[int, float] | None = None

    def step_of(self, msg: can.Message) -> tuple[int, float] | None:
        step = self._step_of(msg)
        if step is not None:
            self.last_step = step
        return step

    def handle(self, msg: can.Message, now: float) -> None:
        self._core.handle(msg, now)

    def tick(self, now: float) -> list[can.Message]:
        return self._core.tick(now)


def _step_decoder(db: cantools.database.can.Database) -> Callable[[can.Message],
                                                                     tuple[int, float] | None]:
    try:
        step = db.get_message_by_name("Step")
    except KeyError:
        return lambda msg: None
    step_id = step.frame_id

    def step_of(msg: can.Message) -> tuple[int, float] | None:
        if msg.arbitration_id != step_id or msg.is_extended_id:
            return None
        values = step.decode(bytes(msg.data), decode_choices=False)
        return int(values["StepIndex"]), float(values["VirtualTime"]) * 1e-6

    return step_of


def replay_into_controller(
    trace: Trace,
    core: CoreLike,
    *,
    db: cantools.database.can.Database | None = None,
    compare: Iterable[str] = DEFAULT_COMPARE,
    mode: str = "auto",
    compare_e2e: bool = True,
    controller_node: str = "Controller",
    on_tick: Callable[[float, list[can.Message]], None] | None = None,
    raw_compare: Mapping[str, int] | Iterable[Any] | None = None,
) -> ReplayResult:
    """Feed ``trace`` into ``core`` and compare the frames it produces.

    Parameters
    ----------
    trace : Trace
        A recording of a run (controller's ``--record``, emulator's, or the demo's).
    core : CoreLike
        A freshly constructed controller core with the configuration to test.
    db : cantools Database, optional
        The bus contract (default: the project's DBC).
    compare : iterable of str
        DBC message names to compare (default: both torque commands).
    mode : ``"auto"``, ``"lockstep"`` or ``"realtime"``
    compare_e2e : bool
        Compare the whole payload (default).  False compares the decoded signals
        except ``E2E_CRC``/``E2E_Counter`` (a recording that started mid-run).
    on_tick : callable, optional
        Called with (tick time, produced frames) after every tick.
    raw_compare : mapping or iterable, optional
        Frames outside the DBC the controller sends, compared byte for byte: a drive
        family's command frames (:func:`family_command_frames`: ``CommandFrame`` s with
        name, id and whether it is 29-bit), or a mapping name -> 29-bit id; every frame
        of the id is compared in order.

    Returns
    -------
    ReplayResult
    """
    db = db or load_dbc()
    compare = tuple(compare)
    cmp_msgs = {}
    for name in compare:
        m = db.get_message_by_name(name)  # KeyError names the unknown message
        cmp_msgs[m.frame_id] = m
    outputs = {m.frame_id for m in db.messages if controller_node in m.senders}
    for key, raw_msg in _raw_table(raw_compare).items():
        cmp_msgs[key] = raw_msg
        outputs.add(key)
    step_of = getattr(core, "step_of", None) or _step_decoder(db)
    if mode == "auto":
        step_id = next((m.frame_id for m in db.messages if m.name == "Step"), None)
        mode = "lockstep" if step_id is not None and bool(
            np.any(trace.arbitration_id == step_id)) else "realtime"
    if mode not in ("lockstep", "realtime"):
        raise ValueError(f"mode must be auto, lockstep or realtime, not {mode!r}")
    marker = next(iter(cmp_msgs), None) if mode == "realtime" else None

    result = ReplayResult(mode=mode)
    pairs = {arb: _Pairing() for arb in cmp_msgs}
    result.per_message = {m.name: {"compared": 0, "mismatched": 0, "missing": 0, "extra": 0}
                          for m in cmp_msgs.values()}
    skip = FLAG_ERROR | FLAG_REMOTE
    adapter = _WithStepOf(core, step_of)
    server = LockstepServer(adapter)
    tick_info: tuple[float, int | None] = (float("nan"), None)
    t_first = t_last = first_tick = None

    def do_tick(now: float, k: int | None, frames: list[can.Message] | None = None) -> None:
        nonlocal tick_info, first_tick
        if first_tick is None:
            first_tick = now
        if frames is None:
            frames = core.tick(now)
        result.ticks += 1
        tick_info = (now, k)
        state, reason = core.state, core.fault_reason
        for f in frames:
            p = pairs.get(f.arbitration_id | _EXT if f.is_extended_id else f.arbitration_id)
            if p is not None:
                p.produced.append((f, now, k, state, reason))
        if on_tick is not None:
            on_tick(now, frames)
        settle()

    def settle() -> None:
        for arb, p in pairs.items():
            while p.produced and p.recorded:
                compare_one(arb, p, *p.recorded.popleft(), p.produced.popleft())

    def compare_one(arb: int, p: _Pairing, row: int, ordinal: int,
                    produced: tuple[can.Message, float, int | None, str, str | None]) -> None:
        msg, now, k, state, reason = produced
        db_msg = cmp_msgs[arb]
        rec = payload(row)
        got = bytes(msg.data)
        stats = result.per_message[db_msg.name]
        stats["compared"] += 1
        result.compared += 1
        raw = isinstance(db_msg, _RawMessage)
        if compare_e2e or raw:
            same = rec == got
        else:
            same = signals_equal(db_msg, rec, got)
        if same:
            result.matched += 1
            return
        result.mismatched += 1
        stats["mismatched"] += 1
        result.last_mismatch_time_s = float(trace.t[row])
        if not raw:
            track_diff(result, db_msg, rec, got)
        dbm = None if raw else db_msg
        if result.first is None:
            result.first = Divergence(
                message=db_msg.name, ordinal=ordinal, trace_index=row,
                time_s=float(trace.t[row]), tick_time_s=now, step_index=k,
                recorded=frame_side(dbm, arb & ~_EXT, rec),
                produced=frame_side(dbm, arb & ~_EXT, got),
                state=state, fault_reason=reason, matched_before=result.matched)

    wall0 = time.perf_counter()
    make_message, payload = trace.message_factory()
    flags, arbs, times = trace.flags.tolist(), trace.arbitration_id.tolist(), trace.t.tolist()
    for i in range(len(trace)):
        if flags[i] & skip:
            continue
        arb = arbs[i]
        if flags[i] & FLAG_EXTENDED:
            arb |= _EXT
        t = times[i]
        if t_first is None:
            t_first = t
        t_last = t
        if arb in outputs:
            p = pairs.get(arb)
            if p is None:
                continue
            if arb == marker:
                do_tick(t, None)
            p.recorded.append((i, p.count))
            p.count += 1
            settle()
            continue
        msg = make_message(i)
        result.inputs += 1
        if mode == "realtime":
            core.handle(msg, t)
            continue
        answer = server.feed(msg)
        if answer is not None:
            step = adapter.last_step
            do_tick(server.t_k, None if step is None else step[0], answer)
    result.wall_s = time.perf_counter() - wall0
    last_tick = tick_info[0]
    for arb, p in pairs.items():
        name = cmp_msgs[arb].name
        # frames of the very last tick may simply be after the end of the recording
        cut = sum(1 for item in p.produced if item[1] == last_tick)
        result.cut_at_end += cut
        result.per_message[name]["missing"] += len(p.recorded)
        result.per_message[name]["extra"] += len(p.produced) - cut
        result.missing += len(p.recorded)
        result.extra += len(p.produced) - cut
        if result.first is None and p.recorded:
            row, ordinal = p.recorded[0]
            result.first = Divergence(
                message=name, ordinal=ordinal, trace_index=row, time_s=float(trace.t[row]),
                tick_time_s=tick_info[0], step_index=tick_info[1],
                recorded=frame_side(None if isinstance(cmp_msgs[arb], _RawMessage)
                                    else cmp_msgs[arb], arb & ~_EXT, trace.payload(row)),
                produced=None,
                state=core.state, fault_reason=core.fault_reason,
                matched_before=result.matched)
    result.final_state, result.final_fault_reason = core.state, core.fault_reason
    if mode == "lockstep":
        t_first, t_last = first_tick, tick_info[0]
    if t_first is not None and t_last is not None and t_last == t_last:
        result.span_s = t_last - t_first
    return result
