"""The JSON payloads written for nearly every frame, formatted from templates.

Two payloads are made for every frame of a trace: its ``/can/raw`` row and, for a frame
of the contract, its decoded message. Both are formatted here without a dict and a JSON
encoder per frame:

* :class:`RawRows`: the raw row's text around the stamp and the payload bytes depends
  only on the frame's id, flags, DLC, direction and channel; it is made once per such
  key and kept. The stamp's text is made once for both rows of a frame.
* :func:`decoded_row`: per message of ``sphere.dbc`` a function generated at start-up
  (as :mod:`can_protocol.codegen` generates the codecs) that formats an accepted frame's
  decoded message from the frame tuple the project's receiver returned: the values are
  the generated codec's, ``raw * scale + offset`` computed as cantools computes them
  (so bit-identical to a cantools decode), ``E2E_CRC`` the payload's first byte (the
  text of a byte, and of a value-table code with its name, from a table). The
  keys and their order are those of :func:`firmware_py.foxglove.convert._decoded`,
  which still decodes every rejected frame with cantools.

Floats are written with ``repr`` as Python's JSON encoder writes them; the codecs
accept finite values only, so there is no NaN to write.
"""

from __future__ import annotations

import json
import operator
from collections.abc import Callable, Sequence
from typing import Any

import can
import cantools

from can_protocol.dbc import MessageLayout

__all__ = ["RawRows", "decoded_row", "stamp_texts"]

_BOOL = ("false", "true")
#: what a raw row's text depends on besides the stamp and the payload
_KEY = operator.attrgetter("arbitration_id", "is_extended_id", "is_remote_frame",
                           "is_error_frame", "is_fd", "dlc", "is_rx", "channel")
_DIRECTION = ("tx", "rx")


class RawRows:
    """``/can/raw`` rows as JSON bytes (keys: t, id, id_hex, extended, remote, error,
    is_fd, dlc, data, direction, channel)."""

    def __init__(self) -> None:
        self._parts: dict[tuple[Any, ...], tuple[str, str]] = {}

    def __call__(self, msg: can.Message) -> bytes:
        key = _KEY(msg)
        parts = self._parts.get(key)
        if parts is None:
            parts = self._parts[key] = _raw_parts(*key)
        mid, tail = parts
        return f'{{"t":{float(msg.timestamp)!r}{mid}{msg.data.hex().upper()}{tail}'.encode()

    def rows(self, frames: Sequence[Any], stamps: Sequence[str]) -> list[bytes]:
        """The rows of ``frames`` (one :meth:`__call__` each, without a call per frame),
        given their stamps as JSON text (:func:`stamp_texts`)."""
        parts, make = self._parts, _raw_parts
        keys = list(map(_KEY, frames))
        for key in set(keys).difference(parts):
            parts[key] = make(*key)
        return [f'{{"t":{t}{p[0]}{m.data.hex().upper()}{p[1]}'.encode()
                for m, t, p in zip(frames, stamps, map(parts.__getitem__, keys), strict=True)]


def stamp_texts(stamps: Sequence[float]) -> list[str]:
    """Stamps [s] as the JSON encoder writes them (``repr`` of the float)."""
    return list(map(repr, map(float, stamps)))


def _raw_parts(fid: int, ext: bool, remote: bool, error: bool, fd: bool, dlc: int, rx: bool,
               channel: Any) -> tuple[str, str]:
    hexid = f"{fid:08X}" if ext else f"{fid:03X}"
    mid = (f',"id":{fid},"id_hex":"0x{hexid}","extended":{_BOOL[ext]},'
           f'"remote":{_BOOL[remote]},"error":{_BOOL[error]},"is_fd":{_BOOL[fd]},'
           f'"dlc":{dlc},"data":"')
    tail = f'","direction":"{_DIRECTION[rx]}","channel":{json.dumps(str(channel or ""))}}}'
    return mid, tail


def _lit(text: str) -> str:
    """Literal text inside the generated f-string."""
    return text.replace("{", "{{").replace("}", "}}")


class _Names(dict):
    """Value-table code -> its JSON string (an undefined code as its number)."""

    def __missing__(self, code: Any) -> str:
        return json.dumps(str(int(code)))


class _Coded(dict):
    """Value-table code -> the JSON text of its value and its name,
    ``<float>,"<Signal>_name":<name>`` (an undefined code named by its number)."""

    def __init__(self, signal: str, names: dict[int, str]) -> None:
        super().__init__()
        self._key = f',{json.dumps(signal + "_name")}:'
        self._names = _Names(names)
        for code in names:
            self[code] = self.__missing__(code)

    def __missing__(self, code: Any) -> str:
        return f"{float(code)!r}{self._key}{self._names[code]}"


#: the JSON text of the byte values as floats (the CRC byte, the alive counter)
_BYTE = tuple(repr(float(b)) for b in range(256))


def decoded_row(message: cantools.database.can.Message, layout: MessageLayout
                ) -> Callable[[str, Any, tuple[Any, ...], bool], bytes] | None:
    """``row(t_text, data, frame, is_rx) -> bytes``: the decoded message of an accepted
    frame of ``message`` (its layout ``layout``), ``t_text`` its stamp as JSON text; None
    when a signal of the DBC is not one of the layout's or of the E2E header (then the
    caller decodes with cantools)."""
    index = {s.name: 2 + k for k, s in enumerate(layout.signals)}   # after node, counter
    env: dict[str, Any] = {"_D": _DIRECTION, "_B": _BYTE}
    text = [_lit('{"t":'), "{t}", _lit(',"integrity":"ok","accepted":true,"direction":"'),
            "{_D[rx]}", _lit('"')]
    for sig in message.signals:
        if sig.name == "E2E_CRC" and (sig.start, sig.length) == (0, 8):
            value, small = "data[0]", True
        elif sig.name == "E2E_Counter" and (sig.start, sig.length) == (8, 4):
            value, small = "f[1]", True
        elif sig.name in index:
            value, small = f"f[{index[sig.name]}]", False
        else:
            return None
        text.append(_lit(f",{json.dumps(sig.name)}:"))
        if sig.choices:
            table = f"_C{len(env)}"
            env[table] = _Coded(sig.name, {int(k): json.dumps(str(v))
                                           for k, v in sig.choices.items()})
            text.append(f"{{{table}[{value}]}}")
        else:
            text.append(f"{{_B[{value}]}}" if small else f"{{float({value})!r}}")
    text = "".join([*text, _lit("}")])
    source = f"def row(t, data, f, rx):\n    return f'{text}'.encode()\n"
    exec(compile(source, f"<row {message.name}>", "exec"), env)   # noqa: S102 - our own text
    row: Callable[[str, Any, tuple[Any, ...], bool], bytes] = env["row"]
    row.source = source        # type: ignore[attr-defined]
    return row
