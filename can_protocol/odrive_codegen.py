"""Generate the ODrive CANSimple payload codecs from the project's ODrive DBC.

Every CANSimple field is little-endian and byte-aligned (u8/u32/u64, i16, float32) except
the heartbeat's one-bit flags, so each message becomes one ``struct`` format; a flag is
cut out of its byte with a shift and a mask. Per message two straight-line functions are
compiled once, as :mod:`can_protocol.codegen` does for ``sphere.dbc``:

* ``decode(data) -> frame``: a payload shorter than the DBC's DLC is padded with zero
  bytes first (an ODrive reads missing bytes of a short frame as 0), one
  ``struct.unpack_from``, scaling where the DBC scales (``raw * scale + offset``, the
  float operations cantools uses), a ``NamedTuple`` of physical values;
* ``encode(*values) -> bytes``: integers rounded as cantools does and range-checked
  against the DBC, floats packed as float32; exactly the DBC's DLC bytes.

CANSimple has no CRC and no counter: a CANSimple frame carries no integrity check of its
own beyond the CAN CRC. The generated source is kept (``ODriveCodec.decode_source``).
"""

from __future__ import annotations

import re
import struct
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import cantools

from can_protocol.errors import EncodeError

__all__ = ["ODriveCodec", "build_codecs", "snake"]

_INT_CODES = {(8, False): "B", (16, False): "H", (32, False): "I", (64, False): "Q",
              (8, True): "b", (16, True): "h", (32, True): "i", (64, True): "q"}


class ODriveCodec(NamedTuple):
    """Generated codec of one CANSimple command."""

    cmd: int
    name: str
    dlc: int
    fields: tuple[str, ...]
    frame_type: type
    decode: Callable[[Any], Any]
    encode: Callable[..., bytes]
    decode_source: str
    encode_source: str


def snake(name: str) -> str:
    """``Pos_Estimate`` -> ``pos_estimate``; ``FET_Temperature`` -> ``fet_temperature``."""
    return re.sub(r"_+", "_", name).lower()


def _layout(msg) -> tuple[str, list[tuple[str, Any]]]:
    """The struct format of ``msg`` and, per signal, how to get it from the items."""
    fmt = "<"
    items: list[int] = []          # start byte of each unpacked item
    pos = 0
    getters: list[tuple[str, Any]] = []
    byte_items: dict[int, int] = {}
    for sig in sorted(msg.signals, key=lambda s: s.start):
        if sig.byte_order != "little_endian":
            raise ValueError(f"{msg.name}.{sig.name}: CANSimple is little-endian")
        first = sig.start // 8
        aligned = sig.start % 8 == 0 and sig.length in (8, 16, 32, 64)
        if aligned:
            if first < pos:
                raise ValueError(f"{msg.name}.{sig.name}: overlapping signals")
            fmt += "x" * (first - pos)
            code = "f" if sig.is_float and sig.length == 32 else (
                "d" if sig.is_float else _INT_CODES[(sig.length, sig.is_signed)])
            fmt += code
            items.append(first)
            pos = first + sig.length // 8
            getters.append((sig.name, ("item", len(items) - 1)))
        else:
            if (sig.start + sig.length - 1) // 8 != first or sig.is_float or sig.is_signed:
                raise ValueError(f"{msg.name}.{sig.name}: only unsigned flags inside a byte "
                                 f"may be unaligned")
            if first not in byte_items:
                if first < pos:
                    raise ValueError(f"{msg.name}.{sig.name}: overlapping signals")
                fmt += "x" * (first - pos) + "B"
                items.append(first)
                byte_items[first] = len(items) - 1
                pos = first + 1
            getters.append((sig.name, ("bits", byte_items[first], sig.start % 8, sig.length)))
    fmt += "x" * (msg.length - pos)
    return fmt, getters


def _sources(msg, fmt: str, getters) -> tuple[str, str]:
    sigs = {s.name: s for s in msg.signals}
    n_items = len(re.findall(r"[A-Za-z]", fmt.replace("x", "")))
    names = [f"i{k}" for k in range(n_items)]
    dec = ["def decode(data):"]
    if msg.length:
        dec.append(f"    if len(data) < {msg.length}:")
        dec.append(f"        data = bytes(data) + ZERO[len(data):{msg.length}]")
        dec.append(f"    {', '.join(names)}{',' if n_items == 1 else ''} = unpack_from(data)")
    values = []
    for sname, how in getters:
        sig = sigs[sname]
        raw = (names[how[1]] if how[0] == "item"
               else f"(({names[how[1]]} >> {how[2]}) & {(1 << how[3]) - 1})")
        if sig.scale != 1 or sig.offset != 0:
            raw = f"({raw} * {sig.scale!r} + {sig.offset!r})"
        values.append(raw)
    dec.append(f"    return new(cls, ({', '.join(values)}{',' if len(values) == 1 else ''}))")
    args = [snake(s) for s, _ in getters]
    enc = [f"def encode({', '.join(args)}):"]
    packed: dict[int, list[str]] = {}
    for (sname, how), arg in zip(getters, args, strict=True):
        sig = sigs[sname]
        if sig.is_float:
            expr = f"float({arg})"
        else:
            lo = int(round(((sig.minimum if sig.minimum is not None else 0) - sig.offset)
                           / sig.scale))
            hi = (1 << sig.length) - 1 if not sig.is_signed else (1 << (sig.length - 1)) - 1
            if sig.maximum is not None:
                hi = min(hi, int(round((sig.maximum - sig.offset) / sig.scale)))
            enc.append(f"    r_{arg} = round(({arg} - {sig.offset!r}) / {sig.scale!r})"
                       if sig.scale != 1 or sig.offset != 0 else f"    r_{arg} = int({arg})")
            enc.append(f"    if not {lo} <= r_{arg} <= {hi}:")
            enc.append(f"        raise bad({sname!r}, {arg})")
            expr = f"r_{arg}" if how[0] == "item" else f"(r_{arg} << {how[2]})"
        packed.setdefault(how[1], []).append(expr)
    exprs = [" | ".join(packed[k]) for k in range(n_items)]
    enc.append(f"    return pack({', '.join(exprs)})")
    return "\n".join(dec) + "\n", "\n".join(enc) + "\n"


def _bad(msg_name: str) -> Callable[[str, Any], EncodeError]:
    def bad(signal: str, value: Any) -> EncodeError:
        return EncodeError(f"{msg_name}.{signal}: {value!r} out of the DBC range")
    return bad


def build_codecs(dbc_path: str | Path) -> dict[int, ODriveCodec]:
    """One codec per command id of the DBC at ``dbc_path`` (messages of node 0)."""
    db = cantools.database.load_file(str(dbc_path))
    out: dict[int, ODriveCodec] = {}
    for msg in db.messages:
        cmd = msg.frame_id
        if not 0 <= cmd <= 0x1F:
            raise ValueError(f"{msg.name}: {dbc_path} lists node 0; id 0x{cmd:X} is not a "
                             f"CANSimple command id")
        name = msg.name.removeprefix("Axis0_")
        fmt, getters = _layout(msg)
        fields = tuple(snake(s) for s, _ in getters)
        frame_type = NamedTuple(name, [(f, Any) for f in fields])  # type: ignore[misc]
        dsrc, esrc = _sources(msg, fmt, getters)
        st = struct.Struct(fmt)
        env = {"unpack_from": st.unpack_from, "pack": st.pack,
               "ZERO": bytes(msg.length), "new": tuple.__new__, "cls": frame_type,
               "bad": _bad(name)}
        exec(compile(dsrc, f"<odrive {name} decode>", "exec"), env)   # noqa: S102
        exec(compile(esrc, f"<odrive {name} encode>", "exec"), env)   # noqa: S102
        out[cmd] = ODriveCodec(cmd, name, msg.length, fields, frame_type, env["decode"],
                               env["encode"], dsrc, esrc)
    return out
