"""The outcome of a replay (:func:`hil_bench.trace.replay.replay_into_controller`): its
counts, the first divergence, and how a recorded and a produced frame are compared
(bytes, or decoded signals without the E2E fields) and shown (:class:`FrameSide`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import cantools

__all__ = ["FrameSide", "Divergence", "ReplayResult", "frame_side", "signals_equal",
           "track_diff"]

_E2E_SIGNALS = frozenset(("E2E_CRC", "E2E_Counter"))


@dataclass(frozen=True)
class FrameSide:
    """One side (recorded or produced) of a compared frame."""

    arbitration_id: int
    data_hex: str
    signals: dict[str, float | str]


@dataclass(frozen=True)
class Divergence:
    """The first compared frame that differs.

    Attributes
    ----------
    message : str
        DBC name of the frame.
    ordinal : int
        Index of this frame among the recorded frames of ``message`` (0-based).
    trace_index : int
        Row of the recorded frame in the trace (0-based, file order).
    time_s : float
        Its timestamp in the file [s].
    tick_time_s : float
        Time the replayed core ticked at when it produced the frame (virtual time
        in lock-step) [s].
    step_index : int or None
        Lock-step step index of that tick.
    recorded, produced : FrameSide or None
        Both sides decoded; ``produced`` is None if the core sent nothing.
    state, fault_reason : str, str or None
        The replayed controller's state right after that tick.
    matched_before : int
        Compared frames that were equal before this one.
    """

    message: str
    ordinal: int
    trace_index: int
    time_s: float
    tick_time_s: float
    step_index: int | None
    recorded: FrameSide
    produced: FrameSide | None
    state: str
    fault_reason: str | None
    matched_before: int


@dataclass
class ReplayResult:
    """Outcome of :func:`replay_into_controller` (``bit_exact`` is the verdict).

    ``extra`` counts produced frames with no recorded counterpart; those of the last
    tick are counted in ``cut_at_end`` instead (the recording may stop mid-tick).
    """

    mode: str
    ticks: int = 0
    inputs: int = 0
    compared: int = 0
    matched: int = 0
    mismatched: int = 0
    missing: int = 0
    extra: int = 0
    cut_at_end: int = 0
    per_message: dict[str, dict[str, int]] = field(default_factory=dict)
    max_abs_diff: dict[str, float] = field(default_factory=dict)
    first: Divergence | None = None
    last_mismatch_time_s: float | None = None
    final_state: str = ""
    final_fault_reason: str | None = None
    wall_s: float = 0.0
    span_s: float = 0.0

    @property
    def recorded(self) -> int:
        """Frames of the compared messages in the trace (0: nothing to compare)."""
        return self.compared + self.missing

    @property
    def bit_exact(self) -> bool:
        """Every compared frame identical and none missing or extra."""
        return (self.compared > 0 and self.mismatched == 0 and self.missing == 0
                and self.extra == 0)

    @property
    def speed(self) -> float:
        """Replayed time span per wall-clock second (multiple of real time)."""
        return self.span_s / self.wall_s if self.wall_s > 0 else float("inf")


def frame_side(db_msg: cantools.database.can.Message | None, arb: int, data: bytes) -> FrameSide:
    """One side of a compared frame, decoded with ``db_msg`` when there is one."""
    signals: dict[str, float | str] = {}
    if db_msg is not None:
        try:
            decoded = db_msg.decode(data, decode_choices=True, scaling=True)
            signals = {k: (v if isinstance(v, int | float) else str(v))
                       for k, v in decoded.items()}
        except Exception as exc:  # a corrupt frame is still worth showing raw
            signals = {"<undecodable>": str(exc)}
    return FrameSide(arb, data.hex().upper(), signals)



def _values(db_msg: cantools.database.can.Message, data: bytes) -> dict[str, Any]:
    try:
        return dict(db_msg.decode(data, decode_choices=False, scaling=True))
    except Exception:
        return {}


def signals_equal(db_msg: cantools.database.can.Message, a: bytes, b: bytes) -> bool:
    """Payloads ``a`` and ``b`` carry the same signal values but for the E2E fields (equal
    bytes when either does not decode)."""
    va, vb = _values(db_msg, a), _values(db_msg, b)
    if not va or not vb:
        return a == b
    return all(va[k] == vb.get(k) for k in va if k not in _E2E_SIGNALS)


def track_diff(result: ReplayResult, db_msg: cantools.database.can.Message, rec: bytes,
                got: bytes) -> None:
    """Keep in ``result.max_abs_diff`` the largest difference of each signal of ``db_msg``
    between a recorded payload ``rec`` and the produced ``got``."""
    va, vb = _values(db_msg, rec), _values(db_msg, got)
    for name, value in va.items():
        if name in _E2E_SIGNALS or name not in vb:
            continue
        key = f"{db_msg.name}.{name}"
        diff = abs(float(value) - float(vb[name]))
        if diff > result.max_abs_diff.get(key, -1.0):
            result.max_abs_diff[key] = diff
