"""What the secure node's sending and receiving sides share: the roles and their node
ids, the identifiers of the frames authentication adds, the contract's authentication
table for a bus, the events a receiver reports, and a fast frame constructor."""


from __future__ import annotations

import functools
from typing import NamedTuple

import can
import cantools

from can_protocol.dbc import render_dbc
from can_protocol.ids import BusConfig
from can_protocol.secoc.contract import AUTH_FUNCTIONS, auth_table
from can_protocol.secoc.status import AuthStatus
from can_protocol.secoc.window import WindowReceiver

__all__ = ["ROLES", "AuthEvent", "Remote", "auth_frame_id", "contract_table", "make_message",
           "role_nodes"]

#: The contract's nodes (the DBC's node names), in the order of :func:`role_nodes`.
ROLES: tuple[str, ...] = ("Controller", "MotorCtrl0", "MotorCtrl1", "Imu", "Bench",
                          "Localizer")


class AuthEvent(NamedTuple):
    """A received frame that was not accepted (or a window that failed).

    ``status``: the outcome; ``sender``: the role it claims to come from; ``message``: the
    DBC name (``AuthWindow_Imu``, ``ArmCmd_Controller``, ``FreshnessSync_Bench``);
    ``frames``: for a window, the frames it covered (already used: an attack or a fault
    on that node's streams); ``synced``: whether that sender had a trip accepted (before
    its first sync every frame of it is unauthenticated, which at start-up is normal).
    """

    status: AuthStatus
    sender: str
    message: str
    frames: int = 0
    synced: bool = True


def role_nodes(bus: BusConfig) -> dict[str, int]:
    """The node id of each role under ``bus``."""
    return {"Controller": bus.controller, "MotorCtrl0": bus.motors[0],
            "MotorCtrl1": bus.motors[1], "Imu": bus.imu, "Bench": bus.bench,
            "Localizer": bus.localizer}


def auth_frame_id(kind: str, node: int) -> int:
    """The identifier of node ``node``'s ``AuthWindow``, ``AuthPdu`` or ``FreshnessSync``
    frame (function-major: the frames authentication adds rank below the contract's)."""
    return AUTH_FUNCTIONS[kind] << 6 | node


@functools.lru_cache(maxsize=8)
def contract_table(bus: BusConfig) -> dict:
    """The contract's authentication table for ``bus``'s node ids and variant."""
    if bus.layout != "function_major":
        raise ValueError("authentication needs bus.layout = 'function_major' (the frames "
                         "it adds have function codes 15..17, beyond CANSimple's 5 bits "
                         "in the node-major layout)")
    db = None if role_nodes(bus) == role_nodes(BusConfig()) \
        else cantools.database.load_string(render_dbc(bus), database_format="dbc")
    return auth_table(db, fd=bus.fd)


_Message = can.Message
_new_message = can.Message.__new__


def make_message(fid: int, data: bytes, fd: bool, timestamp: float) -> can.Message:
    # what can.Message(...) builds, the fields stored straight into the slots (the
    # constructor's argument handling costs more than a MAC)
    m = _new_message(_Message)
    m.timestamp = timestamp
    m.arbitration_id = fid
    m.is_extended_id = False
    m.is_remote_frame = False
    m.is_error_frame = False
    m.channel = None
    m.is_fd = fd
    m.is_rx = True
    m.bitrate_switch = fd
    m.error_state_indicator = False
    m.data = bytearray(data)
    m.dlc = len(data)
    return m


class Remote:
    """What this process verifies of one other role."""

    __slots__ = ("name", "node", "window", "window_id")

    def __init__(self, name: str, node: int) -> None:
        self.name, self.node = name, node
        self.window: WindowReceiver | None = None
        self.window_id = 0
