"""Decode every signal of a trace through the DBC, as arrays, and export it as CSV.

The payload of classic frames is at most 8 bytes, so each frame is one unsigned
64-bit little-endian integer ``raw``; a little-endian (Intel) signal with start bit
``s`` and length ``n`` is ``(raw >> s) & (2**n - 1)``, sign-extended when signed,
then ``value = scale * raw_signal + offset`` (the DBC's physical-value rule).  That
is done for all frames of one ID at once with numpy.  Big-endian (Motorola)
signals, multiplexed messages and frames shorter than the message fall back to
``cantools``' own ``decode`` per frame, so the result always equals cantools'.
"""

from __future__ import annotations

import csv
import os
import re
from dataclasses import dataclass
from pathlib import Path

import cantools
import numpy as np

import can_protocol
from can_protocol.argtypes import check_output_file
from can_protocol.tracefile import printable
from hil_bench.trace.frames import FLAG_ERROR, FLAG_EXTENDED, FLAG_REMOTE, Trace

__all__ = ["DecodedMessage", "DbcError", "decode_trace", "load_dbc", "default_dbc_path",
           "write_csv", "signal_series"]


class DbcError(ValueError):
    """A DBC file that cannot be used: missing, unparsable or without messages (the
    message names the file)."""


def default_dbc_path() -> Path:
    """The project's bus contract, ``can_protocol/sphere.dbc``."""
    return Path(can_protocol.__file__).resolve().parent / "sphere.dbc"


def load_dbc(path: str | os.PathLike[str] | None = None) -> cantools.database.can.Database:
    """Load a DBC (default: the project's) with cantools; the file is read as DBC whatever
    its suffix.  Raises :class:`DbcError` naming the file when it cannot be used."""
    p = Path(path) if path else default_dbc_path()
    if not p.exists():
        raise DbcError(f"no such DBC file: {p}")
    if not p.is_file():
        raise DbcError(f"{p}: not a file")
    try:
        db = cantools.database.load_file(str(p), database_format="dbc")
    except Exception as exc:  # cantools raises its parser's errors, UnicodeDecodeError, ...
        # the parser's message quotes the file; where is enough, the bytes are not shown
        where = re.search(r"line \d+, column \d+", str(exc))
        detail = where.group(0) if where else printable(str(exc), 80)
        raise DbcError(f"{p}: not a readable DBC file ({type(exc).__name__}: {detail})"
                       ) from None
    if not db.messages:
        raise DbcError(f"{p}: no messages in this DBC file")
    return db


@dataclass(frozen=True, eq=False)
class DecodedMessage:
    """All frames of one DBC message in a trace.

    Attributes
    ----------
    name : str
        DBC message name.
    frame_id : int
    rows : (M,) int64
        Indices of these frames in the trace.
    t : (M,) float64
        Their timestamps [s].
    signals : dict of str to (M,) float64
        Physical values (scale and offset applied), NaN where a frame was too short.
    units : dict of str to str
    """

    name: str
    frame_id: int
    rows: np.ndarray
    t: np.ndarray
    signals: dict[str, np.ndarray]
    units: dict[str, str]


def _fast_ok(message: cantools.database.can.Message) -> bool:
    return (not message.is_multiplexed() and message.length <= 8
            and all(s.byte_order == "little_endian" and not s.is_float for s in message.signals))


def _decode_fast(message: cantools.database.can.Message, data: np.ndarray,
                 lengths: np.ndarray) -> dict[str, np.ndarray]:
    raw = np.ascontiguousarray(data[:, :8]).view("<u8")[:, 0]
    short = lengths < message.length
    out: dict[str, np.ndarray] = {}
    for sig in message.signals:
        mask = np.uint64((1 << sig.length) - 1)
        value = (raw >> np.uint64(sig.start)) & mask
        if sig.is_signed:
            signed = value.astype(np.int64)
            signed -= (signed >> (sig.length - 1)) * (1 << sig.length)
            phys = signed.astype(np.float64)
        else:
            phys = value.astype(np.float64)
        phys = phys * sig.scale + sig.offset
        if short.any():
            phys[short] = np.nan
        out[sig.name] = phys
    return out


def _decode_slow(message: cantools.database.can.Message, trace: Trace,
                 rows: np.ndarray) -> dict[str, np.ndarray]:
    out = {s.name: np.full(rows.shape[0], np.nan) for s in message.signals}
    for k, i in enumerate(rows):
        try:
            values = message.decode(trace.payload(int(i)), decode_choices=False, scaling=True)
        except Exception:  # cantools raises several types for short/odd frames
            continue
        for name, value in values.items():
            out[name][k] = float(value)
    return out


def decode_trace(trace: Trace, db: cantools.database.can.Database | None = None,
                 ) -> dict[str, DecodedMessage]:
    """Decode every frame whose ID the DBC knows; returns one entry per message name.

    Error and remote frames, and IDs the DBC does not define, are not decoded (see
    :func:`hil_bench.trace.summary.summarize` for them).
    """
    db = db or load_dbc()
    usable = (trace.flags & (FLAG_ERROR | FLAG_REMOTE)) == 0
    result: dict[str, DecodedMessage] = {}
    for message in db.messages:
        want_ext = FLAG_EXTENDED if message.is_extended_frame else 0
        sel = usable & (trace.arbitration_id == message.frame_id) & (
            (trace.flags & FLAG_EXTENDED) == want_ext)
        rows = np.flatnonzero(sel)
        if rows.size == 0:
            continue
        if _fast_ok(message):
            signals = _decode_fast(message, trace.data[rows], trace.length[rows])
        else:
            signals = _decode_slow(message, trace, rows)
        result[message.name] = DecodedMessage(
            name=message.name, frame_id=message.frame_id, rows=rows, t=trace.t[rows],
            signals=signals, units={s.name: s.unit or "" for s in message.signals})
    return result


def signal_series(decoded: dict[str, DecodedMessage], spec: str) -> tuple[str, np.ndarray,
                                                                          np.ndarray, str]:
    """Find ``Message.Signal`` (or a ``Signal`` name unique in the trace).

    Returns
    -------
    label, t, values, unit
    """
    if "." in spec:
        msg_name, sig_name = spec.split(".", 1)
        dm = decoded.get(msg_name)
        if dm is None or sig_name not in dm.signals:
            raise KeyError(f"no signal {spec!r} in this trace")
        return spec, dm.t, dm.signals[sig_name], dm.units[sig_name]
    hits = [(dm, spec) for dm in decoded.values() if spec in dm.signals]
    if not hits:
        raise KeyError(f"no signal {spec!r} in this trace")
    if len(hits) > 1:
        names = ", ".join(f"{dm.name}.{spec}" for dm, _ in hits)
        raise KeyError(f"signal {spec!r} is ambiguous: {names}")
    dm, _ = hits[0]
    return f"{dm.name}.{spec}", dm.t, dm.signals[spec], dm.units[spec]


def write_csv(trace: Trace, decoded: dict[str, DecodedMessage],
              path: str | os.PathLike[str], auth: list[str] | None = None) -> int:
    """Write one row per decoded frame: time, channel, direction, id, message, signals.

    Signal columns are ``Message.Signal`` for every signal present in the trace;
    a row fills the columns of its own message and leaves the others empty. ``auth``:
    per frame of the trace its authentication status
    (:func:`hil_bench.trace.auth_status.auth_statuses`), an ``auth`` column after
    ``message``. Returns the number of rows written.
    """
    columns: list[tuple[str, str]] = []
    for dm in decoded.values():
        columns.extend((dm.name, s) for s in dm.signals)
    first = 5 if auth is None else 6
    col_index = {c: first + k for k, c in enumerate(columns)}
    header = (["time", "channel", "direction", "id", "message"]
              + ([] if auth is None else ["auth"]) + [f"{m}.{s}" for m, s in columns])
    order: list[tuple[int, DecodedMessage, int]] = []
    for dm in decoded.values():
        order.extend((int(r), dm, k) for k, r in enumerate(dm.rows))
    order.sort(key=lambda item: item[0])
    width = len(header)
    direction_name = {1: "rx", 0: "tx", -1: ""}
    lists = {dm.name: {s: v.tolist() for s, v in dm.signals.items()} for dm in decoded.values()}
    with check_output_file(path).open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        for row, dm, k in order:
            line: list[object] = [""] * width
            line[0] = f"{trace.t[row]:.6f}"
            line[1] = trace.channels[int(trace.channel[row])] if trace.channels else ""
            line[2] = direction_name[int(trace.direction[row])]
            line[3] = f"0x{dm.frame_id:03X}"
            line[4] = dm.name
            if auth is not None:
                line[5] = auth[row]
            for s, values in lists[dm.name].items():
                line[col_index[(dm.name, s)]] = repr(values[k])
            writer.writerow(line)
    return len(order)
