"""The pieces the generated codecs are written from (:mod:`can_protocol.codegen`).

The payload's unpacked items (:func:`payload_items`), the expressions over them of a signal's raw
bits, its physical value and the CRC terms, the items' values from raw signal values for
encoding, and the value tables built once at import that map every raw bit pattern of a
signal to its physical value (or None where the decoder must reject it).
"""

from __future__ import annotations

import functools
import itertools
from typing import Any, NamedTuple

import numpy as np

from can_protocol.dbc import MessageLayout, SignalLayout

__all__ = ["Item", "payload_items", "raw_span", "identity", "phys_expr", "physical",
           "range_is_vacuous", "bound", "crc_terms", "gather_expr", "scatter_expr",
           "signed_expr", "byte_item", "value_table", "shared_value_table", "TABLE_BITS"]

# Signals up to this many bits get a decode value table (2**16 entries at most).
TABLE_BITS = 16


class Item(NamedTuple):
    """One unpacked item of the payload: variable name, bit span ``[lo, hi)``."""

    var: str
    lo: int
    hi: int


def raw_span(sig: SignalLayout) -> tuple[int, int]:
    if sig.signed:
        return -(1 << (sig.length - 1)), (1 << (sig.length - 1)) - 1
    return 0, (1 << sig.length) - 1


def identity(sig: SignalLayout) -> bool:
    return sig.scale == 1 and sig.offset == 0 and not sig.is_float


def phys_expr(sig: SignalLayout, raw: str) -> str:
    if identity(sig):
        return raw
    expr = f"{raw} * {sig.scale!r}"
    return f"{expr} + {sig.offset!r}" if sig.offset != 0 else expr


def physical(sig: SignalLayout, raw: int) -> float:
    """The decoder's physical value of a signed/unsigned raw value (same operations as
    :func:`phys_expr`)."""
    if identity(sig):
        return raw
    return raw * sig.scale + sig.offset if sig.offset != 0 else raw * sig.scale


def range_is_vacuous(sig: SignalLayout) -> bool:
    phys = [physical(sig, r) for r in raw_span(sig)]
    return sig.minimum <= min(phys) and sig.maximum >= max(phys)


def bound(sig: SignalLayout, value: float) -> str:
    """Literal of a range end for a comparison against a physical value. Scaled values
    are floats, and a float literal keeps the comparison float-to-float (faster than
    float-to-int, same result because the end is converted exactly)."""
    if not identity(sig) and isinstance(value, int) and float(value) == value:
        return repr(float(value))
    return repr(value)


def payload_items(layout: MessageLayout) -> tuple[str, list[Item]]:
    """How the payload is unpacked with one ``struct`` call: CRC byte, byte 1, then
    unsigned little-endian words from byte 2 on (32-bit where a 32-bit signal starts on
    the word, so it needs no shift or or, else 16-bit) and a last single byte if one is
    left. Returns the format and the items after the CRC byte."""
    n = layout.dlc
    fmt, items = "<BB", [Item("b1", 8, 16)]
    starts32 = {s.start for s in layout.signals if s.length == 32 and s.start % 8 == 0}
    i = 2
    while i + 1 <= n - 1:
        if 8 * i in starts32 and i + 4 <= n:
            fmt += "I"
            items.append(Item(f"v{i}", 8 * i, 8 * i + 32))
            i += 4
            continue
        fmt += "H"
        items.append(Item(f"w{i}", 8 * i, 8 * i + 16))
        i += 2
    if i == n - 1:
        fmt += "B"
        items.append(Item(f"b{i}", 8 * i, 8 * i + 8))
    return fmt, items


def crc_terms(n: int, items: list[Item], values: dict[str, str]) -> str:
    """``crc_head_table ^ contributions of bytes 2..n-1`` for an ``n``-byte payload;
    ``values[var]`` is the expression of each item's value."""
    terms = [f"k[{values['b1']}]"]
    for item in items[1:]:
        first, value, width = item.lo // 8, values[item.var], item.hi - item.lo
        if width == 32:  # two word lookups: a 2**32-entry table is out of the question
            terms += [f"_W{n - first - 1}[{value} & 0xffff]", f"_W{n - first - 3}[{value} >> 16]"]
        else:
            table = f"_B{n - first}" if width == 8 else f"_W{n - first - 1}"
            terms.append(f"{table}[{value}]")
    return " ^ ".join(terms)


def gather_expr(items: list[Item], start: int, length: int) -> str:
    """Expression of the unsigned raw bits ``[start, start + length)`` from the items."""
    end, pieces = start + length, []
    for item in items:
        a, b = max(start, item.lo), min(end, item.hi)
        if a >= b:
            continue
        expr = item.var if a == item.lo else f"{item.var} >> {a - item.lo}"
        if b < item.hi:
            expr = f"{expr} & {(1 << (b - a)) - 1:#x}"
        if a > start:
            expr = f"({expr}) << {a - start}"
        pieces.append(expr)
    if len(pieces) == 1:
        return pieces[0]
    return " | ".join(p if p.startswith("(") else f"({p})" for p in pieces)


def scatter_expr(item: Item, fields: list[tuple[str, int, int]]) -> str:
    """Expression of one item's unsigned value from the raw values ``(name, start,
    length)`` of the fields overlapping it (two's complement bits for signed raws)."""
    pieces = []
    for name, start, length in fields:
        a, b = max(start, item.lo), min(start + length, item.hi)
        if a >= b:
            continue
        expr = name if a == start else f"{name} >> {a - start}"
        expr = f"{expr} & {(1 << (b - a)) - 1:#x}"
        if a > item.lo:
            expr = f"({expr}) << {a - item.lo}"
        pieces.append(expr)
    if not pieces:
        return "0"
    if len(pieces) == 1:
        return pieces[0]
    return " | ".join(p if p.startswith("(") else f"({p})" for p in pieces)


def signed_expr(sig: SignalLayout, raw: str) -> str:
    if not sig.signed:
        return raw
    sign = 1 << (sig.length - 1)
    return f"(({raw}) ^ {sign:#x}) - {sign:#x}"


def value_table(sig: SignalLayout, members: dict[int, Any] | None) -> tuple[Any, ...]:
    """Physical value (or enum member) of every unsigned raw bit pattern, None where
    the decoder must reject (outside the DBC range, undefined code)."""
    n = 1 << sig.length
    if members is not None:
        raws = itertools.chain(range(n >> 1), range(-(n >> 1), 0)) if sig.signed else range(n)
        return tuple([members.get(r) for r in raws])
    # numpy, not a Python loop: the 16-bit tables are built at import, in every process
    # (the guest under software emulation, a cold start on the robot). The arithmetic is
    # the Python expression's, element by element: float(raw) * scale (+ offset), each an
    # IEEE-754 double operation rounded once, and the same range comparisons.
    raws = (np.concatenate([np.arange(n >> 1), np.arange(-(n >> 1), 0)]) if sig.signed
            else np.arange(n))
    lo, hi = sig.minimum, sig.maximum
    if identity(sig):
        values, inside = raws.tolist(), (raws >= lo) & (raws <= hi)
    else:
        phys = raws.astype(np.float64) * float(sig.scale)
        if sig.offset != 0:
            phys = phys + float(sig.offset)
        values, inside = phys.tolist(), (phys >= lo) & (phys <= hi)
    for k in np.flatnonzero(~inside).tolist():
        values[k] = None
    return tuple(values)


def byte_item(items: list[Item], sig: SignalLayout) -> Item | None:
    """The single-byte item holding all of ``sig``, if any: its value table is then
    indexed by the whole byte (256 entries), which saves the shift and mask."""
    for item in items:
        if item.hi - item.lo == 8 and item.lo <= sig.start and sig.start + sig.length <= item.hi:
            return item
    return None


@functools.cache
def shared_value_table(sig: SignalLayout, enum_cls: type | None, shift: int,
                        item_bits: int) -> tuple[Any, ...]:
    """The value table of ``sig`` (given with name and start cleared, so equal
    definitions share one: TorqueCmd and MotorStatus the torque table, the three gyro
    axes one), indexed by its raw bits, or (``item_bits`` > 0) by the whole unpacked
    byte the signal lies in at bit offset ``shift``."""
    members = None if sig.choices is None else {
        code: (enum_cls(code) if enum_cls is not None else code) for code, _ in sig.choices}
    table = value_table(sig, members)
    if item_bits:
        mask = (1 << sig.length) - 1
        table = tuple(table[v >> shift & mask] for v in range(1 << item_bits))
    return table
