"""Generate the payload codecs of one function from its DBC layout.

For every function the DBC's layout is turned into the source of two straight-line
functions (no loops over signals, no dicts per call), compiled once at import:

* ``decode(node, data) -> frame``: one ``struct`` unpack of the payload into unsigned
  items (CRC byte, byte 1, little-endian 16-bit words from byte 2 on, or a 32-bit word
  where a 32-bit signal starts, a last single byte; a wrong length is the DLC
  rejection); the CRC as an xor of per-position table lookups (CRC8H2F is affine in
  its input, see ``e2e``; a 32-bit word takes two 16-bit lookups), byte 1 and the data
  ID folded into one lookup (``e2e.crc_head_table``, its row picked by the node id);
  then per signal its raw bits
  (the unpacked item itself, or shifts and masks across items) and, for signals of at
  most 16 bits, one lookup in a value table built at import that maps every raw bit
  pattern to its physical value, or to None when the value is outside the DBC range or
  not a defined code. The table holds exactly ``raw * scale + offset`` (the float
  operations cantools uses, so bit-identical values) and the check is the DBC range
  itself, only evaluated once per raw pattern at import instead of once per frame.
  Wider signals are scaled and range-checked inline. The result is a ``NamedTuple``
  built with ``tuple.__new__``.
* ``encode(node, counter, *values, check=True) -> bytes``: range / value-table check,
  ``raw = round((physical - offset) / scale)`` (cantools' rounding), the raw values
  scattered into the same unsigned items, the CRC from them by the same table lookups,
  one ``struct`` pack.

Three variants serve the hot paths: ``message(counters, fid, node, timestamp, fd, *values)``,
the checked encode of the stream's next counter returning the ``can.Message`` itself, and
``stream_decoder(node, st, acc, fd)``, one stream's decoder of a whole ``can.Message``
(frame format, DLC, checks, alive counter) that returns None (and changes nothing) for any
frame the full path would reject; ``secured_decoder(node, st, acc, fd, size)`` is that
decoder for an authenticated frame of ``size`` bytes, reading the payload where it lies in
front of the frame's freshness value and MAC (:mod:`can_protocol.secoc.admission`).

The generated source is kept on the codec (``Codec.decode_source``, ``encode_source``,
``message_source``, ``stream_source``) for review. The expressions it is written from and
the value tables are :mod:`can_protocol.codegen_expr`'s.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from typing import Any, NamedTuple

import can

from can_protocol.codegen_expr import (
    TABLE_BITS,
    bound,
    byte_item,
    crc_terms,
    gather_expr,
    identity,
    payload_items,
    phys_expr,
    range_is_vacuous,
    raw_span,
    scatter_expr,
    shared_value_table,
    signed_expr,
)
from can_protocol.dbc import MessageLayout, SignalLayout
from can_protocol.e2e import crc_byte_table, crc_head_table, crc_word_table
from can_protocol.errors import EncodeError, FrameRejected, RejectReason
from can_protocol.frames import FIELDS, FRAME_TYPES
from can_protocol.ids import Function, data_id

__all__ = ["Codec", "build_codec"]

# The alive counter (low nibble) of every value of payload byte 1: a lookup is cheaper
# than ``b1 & 15`` in CPython 3.11 (subscripts are specialised, bit operations not).
_COUNTER_OF_BYTE1 = tuple(b & 0x0F for b in range(256))
# The alive counter after ``c`` (0..15), wrapping 15 -> 0.
_NEXT_COUNTER = tuple((c + 1) & 0x0F for c in range(16))


class Codec(NamedTuple):
    """Generated codec of one function (see the module docstring)."""

    function: Function
    dlc: int
    decode: Callable[[int, Any], Any]
    encode: Callable[..., bytes]
    decode_source: str
    encode_source: str
    message: Callable[..., Any] = None  # type: ignore[assignment]
    message_source: str = ""
    stream_decoder: Callable[..., Callable[[Any], Any]] = None  # type: ignore[assignment]
    stream_source: str = ""
    secured_decoder: Callable[..., Callable[[Any], Any]] = None  # type: ignore[assignment]
    secured_source: str = ""


def _reject(reason: RejectReason, function: Function) -> Callable[..., FrameRejected]:
    def make(node: int, detail: str) -> FrameRejected:
        return FrameRejected(reason, -1, detail, function, node)
    return make


def _bad_value(function: Function, name: str, value: float, node: int) -> FrameRejected:
    reason = (RejectReason.OUT_OF_RANGE if isinstance(value, int) or math.isfinite(value)
              else RejectReason.NOT_FINITE)
    return FrameRejected(reason, -1, f"{name}={value!r}", function, node)


def _clip_raw(value: Any, sig: SignalLayout) -> int:
    """Raw value for fault injection: finite, rounded and clipped to the bit width."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise EncodeError(f"{sig.name}: not a number: {value!r}") from None
    if not math.isfinite(value):
        raise EncodeError(f"{sig.name}: {value!r} cannot be encoded (integer signal)")
    lo, hi = raw_span(sig)
    raw = round(value) if identity(sig) else round((value - sig.offset) / sig.scale)
    return min(max(raw, lo), hi)


def _decode_source(layout: MessageLayout, tables: dict[int, tuple[str, bool]],
                   stream: bool = False, in_place: bool = False) -> str:
    """``tables[i]``: the index expression of signal i's value table, if it has one, and
    whether the table rejects any raw pattern (holds None).

    ``stream=True``: the source of ``stream_decoder(node, st, acc, fd)`` instead, which
    returns the accepting decoder of one stream, ``decode(msg) -> frame | None``: a
    classic data frame (not extended, remote or error; FD only if ``fd``) of the DLC,
    the same checks and the alive counter (``acc[st[4]][counter]``, the receiver's
    acceptance table and the stream's last counter, set when the frame is accepted, and
    ``st[5]`` the stream's count of accepted frames); any frame that fails a check gives
    None and changes nothing (the receiver's full path then finds and counts the
    rejection).

    ``in_place=True`` (with ``stream``): the source of ``secured_decoder(node, st, acc,
    fd, size)``, the same decoder for a frame of ``size`` data bytes whose leading DLC
    bytes are the payload (a secured frame: the payload, then its FV and MAC), read where
    they are (``struct.unpack_from``); the trailer is the caller's (it checked the MAC)."""
    n = layout.dlc
    fmt, items = payload_items(layout)
    names = ", ".join(["c"] + [item.var for item in items])
    unpack = "_unpack"
    if stream and in_place:
        pad = "    "
        unpack = "_unpack_from"
        lines = ["def secured_decoder(node, st, acc, fd, size):", *_HEAD,
                 "    def decode(msg):",
                 "        data = msg.data",
                 "        if (msg.dlc != size or len(data) != size or msg.is_extended_id",
                 "                or msg.is_remote_frame or msg.is_error_frame",
                 "                or (msg.is_fd and not fd)):",
                 "            return None"]
    elif stream:
        pad = "    "
        lines = ["def stream_decoder(node, st, acc, fd):", *_HEAD,
                 "    def decode(msg):",
                 f"        if (msg.dlc != {n} or msg.is_extended_id or msg.is_remote_frame",
                 "                or msg.is_error_frame or (msg.is_fd and not fd)):",
                 "            return None",
                 "        data = msg.data"]
    else:
        pad = ""
        lines = ["def decode(node, data):"]

    def fail(raise_: str) -> str:
        return f"{pad}        return None" if stream else f"        raise {raise_}"

    lines += [
        f"{pad}    try:",
        f"{pad}        {names} = {unpack}(data)",
        f"{pad}    except (_StructError, TypeError):",
        fail(f"_DLC(node, f'{{data!r}} is not {n} bytes') from None"),
        *([] if stream else _HEAD),
        f"{pad}    if {crc_terms(n, items, {i.var: i.var for i in items})} != c:",
        fail("_CRC(node, 'crc mismatch')"),
    ]
    out = ["node", "counter" if stream else "_CTR[b1]"]
    for i, sig in enumerate(layout.signals):
        raw = gather_expr(items, sig.start, sig.length)
        if i in tables and not tables[i][1]:  # every raw pattern is valid: no check
            out.append(f"_G{i}[{tables[i][0]}]")
        elif i in tables:
            lines += [f"{pad}    p{i} = _G{i}[{tables[i][0]}]",
                      f"{pad}    if p{i} is None:"]
            shown = signed_expr(sig, raw)
            if sig.choices is None:
                shown = phys_expr(sig, f"({shown})")
            lines.append(fail(f"_BAD({sig.name!r}, {shown}, node)"))
            out.append(f"p{i}")
        elif sig.choices is None and identity(sig) and not sig.signed \
                and range_is_vacuous(sig):
            out.append(raw if raw.isidentifier() else f"({raw})")
        else:  # wider than a value table: scale and check inline
            if sig.choices is not None:
                raise ValueError(f"{sig.name}: value tables wider than {TABLE_BITS} bits "
                                 "are not supported")
            lines.append(f"{pad}    p{i} = {phys_expr(sig, f'({signed_expr(sig, raw)})')}")
            if not range_is_vacuous(sig):
                lines += [f"{pad}    if not ({bound(sig, sig.minimum)} <= p{i} <= "
                          f"{bound(sig, sig.maximum)}):",
                          fail(f"_BAD({sig.name!r}, p{i}, node)")]
            out.append(f"p{i}")
    if stream:
        lines += ["        counter = _CTR[b1]",
                  "        if not acc[st[4]][counter]:",
                  "            return None",
                  "        st[4] = counter",
                  "        st[5] += 1"]
    lines.append(f"{pad}    return _new(_CLS, ({', '.join(out)}))")
    if stream:
        lines.append("    return decode")
    return "\n".join(lines) + "\n"


def _encode_source(layout: MessageLayout) -> str:
    n = layout.dlc
    args = ", ".join(f"p{i}" for i in range(len(layout.signals)))
    lines = [f"def encode(node, counter, {args}, check=True):", "    if check:", "      try:"]
    for i, sig in enumerate(layout.signals):
        if sig.choices is not None:
            # the code's raw value by one lookup (an enum member, or any value equal to a
            # defined code): cheaper than a membership test and int() of an IntEnum
            lines += ["        try:",
                      f"            r{i} = _R{i}[p{i}]",
                      "        except KeyError:",
                      f"            raise _ENC({sig.name!r}, p{i}) from None"]
        else:
            lines += [f"        if not ({bound(sig, sig.minimum)} <= p{i} <= "
                      f"{bound(sig, sig.maximum)}):",
                      f"            raise _ENC({sig.name!r}, p{i})"]
    for i, sig in enumerate(layout.signals):
        if sig.choices is not None:
            continue                                   # looked up with its check
        if identity(sig):
            lines.append(f"        r{i} = round(p{i})")
        elif sig.offset != 0:
            lines.append(f"        r{i} = round((p{i} - {sig.offset!r}) / {sig.scale!r})")
        else:
            lines.append(f"        r{i} = round(p{i} / {sig.scale!r})")
    lines += ["      except TypeError as exc:",
              "        raise _ENC('value', f'{exc}') from None",
              "    else:"]
    for i in range(len(layout.signals)):
        lines.append(f"        r{i} = _clip(p{i}, _S{i})")
    fmt, items = payload_items(layout)
    fields = [("counter", 8, 4)] + [(f"r{i}", s.start, s.length)
                                    for i, s in enumerate(layout.signals)]
    for item in items:
        lines.append(f"    {item.var} = {scatter_expr(item, fields)}")
    crc = crc_terms(n, items, {i.var: i.var for i in items})
    lines += [*_HEAD, f"    return _pack({crc}, {', '.join(i.var for i in items)})"]
    return "\n".join(lines) + "\n"


def _message_source(layout: MessageLayout) -> str:
    """``message(counters, fid, node, timestamp, fd, *values) -> can.Message``: the
    checked ``encode`` of the stream's next counter (``counters[fid]``, advanced
    mod 16 only once the payload is built) and the ``can.Message`` a sender builds, its
    fields stored straight into the slots (what ``Message.__init__`` stores for a classic
    or FD data frame with that DLC and payload, without its argument handling)."""
    n = layout.dlc
    args = ", ".join(f"p{i}" for i in range(len(layout.signals)))
    body = _encode_source(layout).splitlines()
    checked = body[2:body.index("    else:")]            # the try block of check=True
    scatter = body[body.index("    else:") + 1 + len(layout.signals):-len(_HEAD) - 1]
    crc = body[-1].removeprefix("    return _pack(").removesuffix(")")
    lines = [f"def message(counters, fid, node, timestamp, fd, {args}):",
             "    counter = counters[fid]",
             *(line[2:] for line in checked), *scatter, *_HEAD,
             f"    data = _bytearray(_pack({crc}))",
             "    m = _new_message(_Message)",
             "    m.timestamp = timestamp",
             "    m.arbitration_id = fid",
             "    m.is_extended_id = False",
             "    m.is_remote_frame = False",
             "    m.is_error_frame = False",
             "    m.channel = None",
             "    m.is_fd = fd",
             "    m.is_rx = True",
             "    m.bitrate_switch = fd",
             "    m.error_state_indicator = False",
             "    m.data = data",
             f"    m.dlc = {n}",
             "    counters[fid] = _NEXT[counter]",
             "    return m"]
    return "\n".join(lines) + "\n"


def _encode_error(name: str, value: Any) -> EncodeError:
    return EncodeError(f"{name}: {value!r} is NaN/Inf, outside the DBC range or not a "
                       "defined code")


# The CRC head row of the frame's node: ``_K`` is indexed by the node id itself (0..63;
# -64..-1 give the same rows as ``node & 15``), one bit operation less per frame; other
# ids take the ``node & 15`` row of ``_K16`` (the try costs nothing in CPython 3.11).
_HEAD = ["    try:", "        k = _K[node]", "    except IndexError:",
         "        k = _K16[node & 15]"]


def _node_heads(length: int, function: int) -> tuple[tuple[int, ...], ...]:
    """``crc_head_table`` rows for node ids 0..63 (see ``_HEAD``)."""
    heads = crc_head_table(length, function)
    return tuple(heads[n & 15] for n in range(64))


def _check_layout(layout: MessageLayout) -> None:
    for sig in layout.signals:
        if sig.is_float:
            raise ValueError(f"{sig.name}: float signals are not supported by the codecs")
        if sig.start < 12 or sig.start + sig.length > 8 * layout.dlc:
            raise ValueError(f"{sig.name}: bits {sig.start}|{sig.length} outside the "
                             f"payload after the E2E header")


def build_codec(layout: MessageLayout) -> Codec:
    """Compile the decode/encode functions of ``layout`` (done once, at import)."""
    _check_layout(layout)
    function = layout.function
    namespace: dict[str, Any] = {
        "_K": _node_heads(layout.dlc, int(function)),
        "_K16": crc_head_table(layout.dlc, int(function)),
        "_CTR": _COUNTER_OF_BYTE1,
        "_new": tuple.__new__,
        "_CLS": FRAME_TYPES[function],
        "_DLC": _reject(RejectReason.DLC, function),
        "_CRC": _reject(RejectReason.CRC, function),
        "_BAD": lambda name, value, node: _bad_value(function, name, value, node),
        "_ENC": _encode_error,
        "_clip": _clip_raw,
    }
    fmt, items = payload_items(layout)
    tables: dict[int, tuple[str, bool]] = {}
    for i, ((_, _, enum_cls), sig) in enumerate(zip(FIELDS[function], layout.signals,
                                                    strict=True)):
        namespace[f"_S{i}"] = sig
        members = None
        if sig.choices is not None:
            members = {code: (enum_cls(code) if enum_cls is not None else code)
                       for code, _ in sig.choices}
            namespace[f"_R{i}"] = {code: int(code) for code in members}
        needs_check = sig.choices is not None or not range_is_vacuous(sig)
        byte = byte_item(items, sig)
        if sig.length <= TABLE_BITS and (needs_check or sig.signed or not identity(sig)
                                          or byte is not None):
            shift, bits = (sig.start - byte.lo, 8) if byte is not None else (0, 0)
            table = namespace[f"_G{i}"] = shared_value_table(
                sig._replace(name="", start=0), enum_cls, shift, bits)
            index = byte.var if byte is not None else gather_expr(items, sig.start, sig.length)
            tables[i] = (index, None in table)
    namespace["_unpack"] = struct.Struct(fmt).unpack
    namespace["_unpack_from"] = struct.Struct(fmt).unpack_from
    namespace["_pack"] = struct.Struct(fmt).pack
    namespace["_StructError"] = struct.error
    for item in items[1:]:
        m = layout.dlc - item.lo // 8
        if item.hi - item.lo == 8:
            namespace[f"_B{m}"] = crc_byte_table(m)
        else:
            namespace[f"_W{m - 1}"] = crc_word_table(m - 1)
        if item.hi - item.lo == 32:
            namespace[f"_W{m - 3}"] = crc_word_table(m - 3)
    namespace.update(_Message=can.Message, _new_message=can.Message.__new__,
                     _bytearray=bytearray, _NEXT=_NEXT_COUNTER)
    dec_src, enc_src = _decode_source(layout, tables), _encode_source(layout)
    msg_src, stream_src = _message_source(layout), _decode_source(layout, tables, stream=True)
    exec(compile(dec_src, f"<can_protocol decode {function.name}>", "exec"), namespace)
    exec(compile(enc_src, f"<can_protocol encode {function.name}>", "exec"), namespace)
    exec(compile(msg_src, f"<can_protocol message {function.name}>", "exec"), namespace)
    exec(compile(stream_src, f"<can_protocol stream {function.name}>", "exec"), namespace)
    secured_src = _decode_source(layout, tables, stream=True, in_place=True)
    exec(compile(secured_src, f"<can_protocol secured {function.name}>", "exec"), namespace)
    assert data_id(function, 0) == (int(function) & 0x0F) << 4  # crc_head_table's data ID
    return Codec(function, layout.dlc, namespace["decode"], namespace["encode"], dec_src,
                 enc_src, namespace["message"], msg_src, namespace["stream_decoder"],
                 stream_src, namespace["secured_decoder"], secured_src)
