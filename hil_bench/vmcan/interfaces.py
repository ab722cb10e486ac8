"""Interface specs of the vcan harness: ``"vcan0"`` (classic CAN) or ``"vcan3@fd"`` (the
same interface with the CAN FD MTU, so that sockets may send and receive FD frames)."""

from __future__ import annotations

from typing import NamedTuple

__all__ = ["CANFD_MTU", "VcanSpec", "parse_interface"]

#: ``sizeof(struct canfd_frame)``: a vcan interface with this MTU carries FD frames.
CANFD_MTU = 72


class VcanSpec(NamedTuple):
    name: str
    fd: bool


def parse_interface(spec: str) -> VcanSpec:
    """``"vcan3@fd"`` -> ``VcanSpec("vcan3", True)``; anything after ``@`` but ``fd`` is
    an error, as is an empty name."""
    name, sep, option = spec.partition("@")
    if not name or (sep and option != "fd"):
        raise ValueError(f"interface {spec!r}: expected NAME or NAME@fd")
    return VcanSpec(name, bool(sep))
