"""The authentication part of the bus contract, read from the DBC attributes.

``sphere.dbc`` says per message how it is authenticated on classic CAN
(``SecOCClassic``: ``None``, ``InFrame``, ``Window``, ``Separate``) and on the CAN FD
variant (``SecOCFD``: ``None``, ``InFrame``), with the MAC and freshness-value bits of
each (``SecOCMacBits``/``SecOCFreshnessBits``, ``...FD``) and its SecOC data ID
(``SecOCDataID``); the network attributes give the stream-authenticator window
(``SecOCWindowPeriods``) and the full freshness value's width. ``sphere_secoc.dbc``
defines the frames the schemes add: the stream authenticators (``AuthWindow_<node>``),
the cryptographic PDUs (``AuthPdu_<node>``) and the freshness syncs
(``FreshnessSync_<node>``). docs/protocol.md ("Authentication") explains the choice.
"""

from __future__ import annotations

import enum
import functools
from pathlib import Path
from typing import NamedTuple

import cantools

from can_protocol.dbc import DBC_PATH, load_database

__all__ = [
    "AUTH_FUNCTIONS",
    "AuthSpec",
    "Scheme",
    "SECOC_DBC_PATH",
    "auth_table",
    "load_secoc_database",
    "window_periods",
]

SECOC_DBC_PATH = DBC_PATH.with_name("sphere_secoc.dbc")

#: function codes of the frames authentication adds (below every frame of the contract)
AUTH_FUNCTIONS = {"AuthWindow": 15, "AuthPdu": 16, "FreshnessSync": 17}


class Scheme(enum.Enum):
    """Where a message's MAC and freshness value travel."""

    NONE = "None"          # not authenticated (accepted from anyone)
    IN_FRAME = "InFrame"   # appended to the frame: payload || FV low bits || MAC
    WINDOW = "Window"      # covered by the sender's stream authenticator (AuthWindow)
    SEPARATE = "Separate"  # a cryptographic PDU (AuthPdu) follows; held until verified


class AuthSpec(NamedTuple):
    """How one message is authenticated in one variant (classic or FD).

    ``mac_bits``/``fv_bits`` are those of the MAC and truncated freshness value that
    authenticate it, wherever they travel (in the frame, in the cryptographic PDU, in
    the stream authenticator); ``trailer_bytes`` is what the frame itself grows by.
    """

    name: str
    frame_id: int
    sender: str
    dlc: int
    scheme: Scheme
    mac_bits: int
    fv_bits: int
    data_id: int

    @property
    def authenticated(self) -> bool:
        """Whether a receiver needs a valid MAC to act on the message."""
        return self.scheme is not Scheme.NONE

    @property
    def trailer_bytes(self) -> int:
        """Bytes the secured frame adds to the authentic payload (in-frame only)."""
        if self.scheme is not Scheme.IN_FRAME:
            return 0
        return (self.mac_bits + self.fv_bits + 7) // 8


def load_secoc_database(
        path: str | Path = SECOC_DBC_PATH) -> cantools.database.can.Database:
    """The frames that authentication adds (``sphere_secoc.dbc``), strict."""
    return cantools.database.load_file(str(path), database_format="dbc", strict=True)


def _attr(msg, name: str):
    attrs = msg.dbc.attributes if msg.dbc is not None else {}
    if name not in attrs:
        raise ValueError(f"{msg.name}: DBC attribute {name} missing")
    return attrs[name]


def _scheme(msg, name: str) -> Scheme:
    attr = _attr(msg, name)
    choices = attr.definition.choices
    value = attr.value
    label = choices[value] if isinstance(value, int) else str(value)
    return Scheme(label)


def auth_table(db: cantools.database.can.Database | None = None,
               fd: bool = False) -> dict[int, AuthSpec]:
    """Per frame id of ``sphere.dbc``: its :class:`AuthSpec` for classic CAN or CAN FD.

    Checks what the schemes need: a MAC of 16..128 bits on every authenticated message,
    in-frame trailers that fit the variant (8 bytes classic, 64 FD), and unique data IDs.
    """
    db = load_database() if db is None else db
    suffix = "FD" if fd else ""
    scheme_attr = "SecOCFD" if fd else "SecOCClassic"
    table: dict[int, AuthSpec] = {}
    for msg in db.messages:
        spec = AuthSpec(msg.name, msg.frame_id, msg.senders[0] if msg.senders else "",
                        msg.length, _scheme(msg, scheme_attr),
                        int(_attr(msg, f"SecOCMacBits{suffix}").value),
                        int(_attr(msg, f"SecOCFreshnessBits{suffix}").value),
                        int(_attr(msg, "SecOCDataID").value))
        if spec.authenticated and not 16 <= spec.mac_bits <= 128:
            raise ValueError(f"{msg.name}: a MAC of {spec.mac_bits} bits (16..128 expected)")
        if spec.scheme is Scheme.IN_FRAME and spec.fv_bits % 8 + spec.mac_bits % 8:
            raise ValueError(f"{msg.name}: in-frame MAC and FV must be whole bytes")
        limit = 64 if fd else 8
        if spec.dlc + spec.trailer_bytes > limit:
            raise ValueError(f"{msg.name}: {spec.dlc} + {spec.trailer_bytes} bytes do not "
                             f"fit a {'CAN FD' if fd else 'classic'} frame")
        table[msg.frame_id] = spec
    ids = [s.data_id for s in table.values()]
    if len(ids) != len(set(ids)):
        raise ValueError("SecOCDataID values are not unique")
    return table


def window_periods(db: cantools.database.can.Database | None = None) -> int:
    """Control periods per stream authenticator on classic CAN (``SecOCWindowPeriods``);
    of the shipped ``sphere.dbc`` when ``db`` is None (read once per process)."""
    if db is None:
        return _shipped_window_periods()
    return int(db.dbc.attributes["SecOCWindowPeriods"].value)


@functools.cache
def _shipped_window_periods() -> int:
    # every secure node asks; loading the DBC is most of a node's construction (19 of
    # 20 ms), and the shipped contract does not change while a process runs
    return window_periods(load_database())
