"""Read the layouts of the contract out of ``sphere.dbc`` and check the DBC's shape.

:func:`layouts` is what the hot-path codecs are generated from. It checks that every
DBC message is an instance of a known function at the default node ids, that all
instances of one function share one layout, that every message starts with the E2E
CRC (0|8) and alive counter (8|4), and that the signals are the ones ``frames.FIELDS``
names, with value tables equal to the enums.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import NamedTuple

import cantools

from can_protocol.frames import DBC_NAMES, FIELDS
from can_protocol.ids import BusConfig, Function, data_id, frame_id, id_table, split_frame_id

__all__ = [
    "DBC_PATH",
    "MessageLayout",
    "SignalLayout",
    "layouts",
    "load_database",
    "render_dbc",
]

DBC_PATH = Path(__file__).with_name("sphere.dbc")
CRC_SIGNAL = "E2E_CRC"
COUNTER_SIGNAL = "E2E_Counter"


class SignalLayout(NamedTuple):
    """One signal: bit start/length (Intel), sign, physical = raw * scale + offset,
    DBC [minimum, maximum], float flag and value-table codes (None if no table)."""

    name: str
    start: int
    length: int
    signed: bool
    scale: float
    offset: float
    minimum: float
    maximum: float
    is_float: bool
    choices: tuple[tuple[int, str], ...] | None


class MessageLayout(NamedTuple):
    """The layout of one function: DLC and its value signals in ``FIELDS`` order."""

    function: Function
    dlc: int
    signals: tuple[SignalLayout, ...]


def load_database(path: str | Path = DBC_PATH) -> cantools.database.can.Database:
    """Load the DBC with cantools (strict: overlapping signals are an error)."""
    return cantools.database.load_file(str(path), database_format="dbc", strict=True)


def _signal(sig) -> SignalLayout:
    if sig.byte_order != "little_endian" or sig.is_multiplexer or sig.multiplexer_ids:
        raise ValueError(f"{sig.name}: only Intel, non-multiplexed signals are supported")
    if sig.minimum is None or sig.maximum is None:
        raise ValueError(f"{sig.name}: the DBC must give a range")
    scale, offset = sig.conversion.scale, sig.conversion.offset
    if isinstance(scale, int) and scale != 1:
        raise ValueError(f"{sig.name}: integer scales other than 1 are not supported")
    _check_edges(sig.name, sig.length, sig.is_signed, scale, offset, sig.minimum, sig.maximum)
    choices = None
    if sig.choices:
        choices = tuple(sorted((int(k), str(v)) for k, v in sig.choices.items()))
    return SignalLayout(sig.name, sig.start, sig.length, sig.is_signed, scale, offset,
                        sig.minimum, sig.maximum, sig.is_float, choices)


def _check_edges(name: str, length: int, signed: bool, scale: float, offset: float,
                 minimum: float, maximum: float) -> None:
    """The range ends must encode to raw values inside the bit width and decode back
    inside the range, or a value the encoder accepts could wrap or be rejected."""
    lo, hi = (-(1 << (length - 1)), (1 << (length - 1)) - 1) if signed else (0, (1 << length) - 1)
    for end in (minimum, maximum):
        raw = round(end) if scale == 1 and offset == 0 else round((end - offset) / scale)
        back = raw * scale + offset
        if not (lo <= raw <= hi and minimum <= back <= maximum):
            raise ValueError(f"{name}: range end {end!r} encodes to raw {raw}, outside "
                             f"{lo}..{hi} or decoding to {back!r} outside the range")


def _function_of(msg) -> Function:
    found = split_frame_id(BusConfig(), msg.frame_id)
    if found is None:
        raise ValueError(f"{msg.name}: 0x{msg.frame_id:03X} names no function")
    function, node = found
    prefix = DBC_NAMES[function]
    if msg.name != prefix and not msg.name.startswith(prefix + "_"):
        raise ValueError(f"{msg.name}: 0x{msg.frame_id:03X} is function {function.name}, "
                         f"expected a name starting with {prefix}")
    attrs = msg.dbc.attributes if msg.dbc is not None else {}
    if "E2EDataID" in attrs and attrs["E2EDataID"].value != data_id(function, node):
        raise ValueError(f"{msg.name}: E2EDataID attribute differs from data_id()")
    return function


def _message_layout(function: Function, msg) -> MessageLayout:
    by_name = {s.name: s for s in msg.signals}
    crc, counter = by_name.get(CRC_SIGNAL), by_name.get(COUNTER_SIGNAL)
    if crc is None or (crc.start, crc.length, crc.is_signed) != (0, 8, False):
        raise ValueError(f"{msg.name}: {CRC_SIGNAL} must be the unsigned signal 0|8")
    if counter is None or (counter.start, counter.length, counter.is_signed) != (8, 4, False):
        raise ValueError(f"{msg.name}: {COUNTER_SIGNAL} must be the unsigned signal 8|4")
    wanted = [sig for _, sig, _ in FIELDS[function]]
    have = set(by_name) - {CRC_SIGNAL, COUNTER_SIGNAL}
    if have != set(wanted):
        raise ValueError(f"{msg.name}: signals {sorted(have)}, expected {sorted(wanted)}")
    signals = tuple(_signal(by_name[name]) for name in wanted)
    for (_, name, enum_cls), sig in zip(FIELDS[function], signals, strict=True):
        if enum_cls is not None:
            table = tuple((int(m), m.name) for m in enum_cls)
            if sig.choices != tuple(sorted(table)):
                raise ValueError(f"{msg.name}.{name}: value table differs from {enum_cls.__name__}")
    if msg.is_extended_frame or msg.is_fd:
        raise ValueError(f"{msg.name}: classic frames with 11-bit ids only")
    return MessageLayout(function, msg.length, signals)


def layouts(db: cantools.database.can.Database | None = None) -> dict[Function, MessageLayout]:
    """The layout of every function, read from (and checked against) the DBC."""
    db = load_database() if db is None else db
    found: dict[Function, MessageLayout] = {}
    for msg in db.messages:
        function = _function_of(msg)
        layout = _message_layout(function, msg)
        if found.setdefault(function, layout) != layout:
            raise ValueError(f"{msg.name}: layout differs from the other {function.name} messages")
    missing = set(Function) - set(found)
    if missing:
        raise ValueError(f"DBC lacks functions {sorted(f.name for f in missing)}")
    expected = {fid for _, _, fid in id_table(BusConfig())}
    have = {m.frame_id for m in db.messages}
    if have != expected:
        raise ValueError(f"DBC ids {sorted(have)} differ from the default id table "
                         f"{sorted(expected)}")
    return found


def render_dbc(config: BusConfig) -> str:
    """The DBC text of the contract for the node ids and layout of ``config``.

    ``sphere.dbc`` lists the messages for the default node ids; a bus configured with
    other ids needs its own file for ``cantools decode`` and other DBC tools. Each
    message keeps its name and layout and gets the id and E2E data ID of the same role
    (controller, motor 0/1, IMU, bench, localizer) under ``config``.
    """
    default = BusConfig()
    roles = {default.controller: config.controller, default.motors[0]: config.motors[0],
             default.motors[1]: config.motors[1], default.imu: config.imu,
             default.bench: config.bench, default.localizer: config.localizer}
    db = load_database()
    for msg in db.messages:
        function, node = _default_split(msg.frame_id)
        new_node = roles[node]
        msg.frame_id = frame_id(config, function, new_node)
        did = data_id(function, new_node)
        msg.dbc.attributes["E2EDataID"].value = did
        if "SecOCDataID" in msg.dbc.attributes:  # the function-major id, in any layout
            msg.dbc.attributes["SecOCDataID"].value = int(function) << 6 | new_node
        msg.comment = re.sub(r"node id \d+, E2E data ID 0x[0-9A-F]{2}",
                             f"node id {new_node}, E2E data ID 0x{did:02X}", msg.comment)
    return db.as_dbc_string()


def _default_split(arbitration_id: int) -> tuple[Function, int]:
    found = split_frame_id(BusConfig(), arbitration_id)
    if found is None:
        raise ValueError(f"0x{arbitration_id:03X} names no function")
    return found
