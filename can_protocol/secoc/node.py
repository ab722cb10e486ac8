"""One process's authenticated side of the bus: frames in, frames out, no clock.

:class:`SecureNode` applies the contract's authentication (``sphere.dbc``'s SecOC
attributes, :func:`~can_protocol.secoc.contract.auth_table`) to the frames of the roles a
process plays (the controller plays ``Controller``; the emulator ``MotorCtrl0``,
``MotorCtrl1``, ``Imu``, ``Localizer`` and ``Bench``; ``firmware-py command`` plays
``Bench``):

* :meth:`SecureNode.protect` takes the frames the process is about to send, in order, and
  returns what goes on the bus: in-frame trailers appended, a cryptographic PDU after
  each ``Separate`` frame, the ``Window`` frames covered, the freshness syncs due first;
* :meth:`SecureNode.end_period` closes a control period (every ``SecOCWindowPeriods``
  the roles' stream authenticators);
* :meth:`SecureNode.admit` takes one received frame and returns the frame the contract's
  receiver should see (the authentic payload of a verified frame, a covered frame as it
  came, a held frame once its PDU verified it), or None (dropped, or held). Every
  outcome other than OK and PENDING is an :class:`AuthEvent` in :attr:`events`, which the
  host drains and acts on (the controller: a failed window is a fault, a refused
  command is counted against the stream, docs/protocol.md "Authentication").

Frames the contract does not describe (a drive family's own framing) pass through both
ways unchanged: drives that cannot check a MAC are the trust boundary of docs/drives.md.
"""

from __future__ import annotations

import functools
from collections import Counter
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import NamedTuple

import can
import cantools

from can_protocol.dbc import render_dbc
from can_protocol.ids import BusConfig
from can_protocol.secoc.contract import AUTH_FUNCTIONS, Scheme, auth_table, window_periods
from can_protocol.secoc.keys import KeyRing, load_key_file
from can_protocol.secoc.manager import FreshnessManager
from can_protocol.secoc.pdu import HeldPdu, RxStream, TxStream
from can_protocol.secoc.status import AuthStatus
from can_protocol.secoc.window import WindowReceiver, WindowSender

__all__ = ["ROLES", "AuthEvent", "SecureNode", "auth_frame_id", "contract_table",
           "open_secure_node", "role_nodes"]

#: The contract's nodes (the DBC's node names), in the order of :func:`role_nodes`.
ROLES: tuple[str, ...] = ("Controller", "MotorCtrl0", "MotorCtrl1", "Imu", "Bench",
                          "Localizer")

_OK, _PENDING = AuthStatus.OK, AuthStatus.PENDING
_UNAUTHENTICATED = AuthStatus.UNAUTHENTICATED
# receivers hold a window of at most this many frames per covered message and period
_FRAMES_PER_PERIOD = 2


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


def _message(fid: int, data: bytes, fd: bool, timestamp: float) -> can.Message:
    return can.Message(arbitration_id=fid, data=data, is_extended_id=False, is_fd=fd,
                       bitrate_switch=fd, timestamp=timestamp)


class _Remote:
    """What this process verifies of one other role."""

    __slots__ = ("name", "node", "window", "window_id")

    def __init__(self, name: str, node: int) -> None:
        self.name, self.node = name, node
        self.window: WindowReceiver | None = None
        self.window_id = 0


class SecureNode:
    """The authenticated frames of the roles ``roles`` on ``bus`` (module docstring).

    Parameters
    ----------
    roles : the roles this process plays (:data:`ROLES`), the first one receiving; none
        for a monitor that only verifies (a trace's frames, the console).
    bus : node ids and the variant (``bus.fd``).
    keys : the key file's keys (senders use the current one).
    state_dir : one freshness file per role (``<role>.json``), persisted before use.
    create : start from no freshness file (a node set up for the first time, or a
        throwaway bench); otherwise a missing file is an error.
    """

    def __init__(self, roles: Sequence[str], bus: BusConfig, keys: KeyRing,
                 state_dir: str | Path, *, create: bool = False) -> None:
        unknown = [r for r in roles if r not in ROLES]
        if unknown:
            raise ValueError(f"roles must be among {ROLES}, got {list(roles)!r}")
        self.roles = tuple(roles)
        self.bus = bus
        self.fd = bus.fd
        table = contract_table(bus)
        nodes = role_nodes(bus)
        state_dir = Path(state_dir)
        if create:
            state_dir.mkdir(mode=0o700, parents=True, exist_ok=True)
        self.managers = {r: FreshnessManager(nodes[r], keys, state_dir / f"{r}.json",
                                             create=create) for r in self.roles}
        self._rx_manager = (self.managers[self.roles[0]] if self.roles else
                            FreshnessManager(0, keys, state_dir / "monitor.json",
                                             create=create))
        self.periods_per_window = window_periods()
        self._period = 0
        # sending: per frame id (scheme, tx stream or window sender, data id)
        self._tx: dict[int, tuple[Scheme, TxStream | WindowSender, int, int]] = {}
        self._windows: list[tuple[str, WindowSender, int]] = []
        for role in self.roles:
            manager = self.managers[role]
            covered = [s for s in table.values() if s.sender == role
                       and s.scheme is Scheme.WINDOW]
            sender = None
            if covered:
                sender = WindowSender(auth_frame_id("AuthWindow", nodes[role]),
                                      tuple(s.data_id for s in covered))
                manager.add_tx(sender)
                self._windows.append((role, sender, auth_frame_id("AuthWindow",
                                                                  nodes[role])))
            for spec in table.values():
                if spec.sender != role or spec.scheme is Scheme.NONE:
                    continue
                if spec.scheme is Scheme.WINDOW:
                    self._tx[spec.frame_id] = (Scheme.WINDOW, sender, spec.data_id, 0)
                else:
                    stream = TxStream(spec.data_id, spec.mac_bits, spec.fv_bits, self.fd)
                    manager.add_tx(stream)
                    self._tx[spec.frame_id] = (spec.scheme, stream, spec.data_id,
                                               auth_frame_id("AuthPdu", nodes[role]))
        # receiving: every frame of the other roles
        self._remotes: dict[str, _Remote] = {r: _Remote(r, nodes[r]) for r in ROLES
                                             if r not in self.roles}
        rx = self._rx_manager
        self._rx: dict[int, tuple] = {}
        held_by_pdu: dict[int, dict[int, HeldPdu]] = {}
        for name, remote in self._remotes.items():
            covered = [s for s in table.values() if s.sender == name
                       and s.scheme is Scheme.WINDOW]
            if covered:
                remote.window_id = auth_frame_id("AuthWindow", remote.node)
                remote.window = WindowReceiver(
                    remote.window_id, tuple(s.data_id for s in covered),
                    _FRAMES_PER_PERIOD * self.periods_per_window * len(covered))
                rx.add_rx(remote.node, remote.window)
                self._rx[remote.window_id] = ("window_auth", remote, None)
            for spec in table.values():
                if spec.sender != name:
                    continue
                if spec.scheme is Scheme.NONE:
                    self._rx[spec.frame_id] = ("none", remote, spec)
                elif spec.scheme is Scheme.WINDOW:
                    self._rx[spec.frame_id] = ("window", remote, spec)
                else:
                    stream = RxStream(spec.data_id, spec.dlc, spec.mac_bits, spec.fv_bits,
                                      self.fd)
                    rx.add_rx(remote.node, stream)
                    if spec.scheme is Scheme.IN_FRAME:
                        self._rx[spec.frame_id] = ("in_frame", remote, (spec, stream))
                    else:
                        held = HeldPdu(stream, spec.frame_id >> 6)
                        pdu_id = auth_frame_id("AuthPdu", remote.node)
                        held_by_pdu.setdefault(pdu_id, {})[held.link] = (held,
                                                                         spec.frame_id)
                        self._rx[spec.frame_id] = ("separate", remote, (spec, held))
            self._rx[auth_frame_id("FreshnessSync", remote.node)] = ("sync", remote, None)
        for pdu_id, held in held_by_pdu.items():
            remote = next(r for r in self._remotes.values()
                          if auth_frame_id("AuthPdu", r.node) == pdu_id)
            self._rx[pdu_id] = ("pdu", remote, held)
        self._own_ids = {auth_frame_id(k, nodes[r]) for r in self.roles
                         for k in AUTH_FUNCTIONS}
        #: what was not accepted since the host last drained it
        self.events: list[AuthEvent] = []
        #: received frames per outcome (``AuthStatus``) since construction
        self.counts: Counter[AuthStatus] = Counter()
        #: the outcome of the last admitted frame and the role it claims to come from
        #: (None: a frame the contract does not describe)
        self.last_status: AuthStatus | None = None
        self.last_sender: str | None = None
        self._syncs: list[can.Message] = []
        self._answer = False
        self.started = False

    # -- set-up and resynchronisation ---------------------------------------------------
    def start(self, timestamp: float = 0.0, request: bool = True) -> list[can.Message]:
        """A new trip of every role (persisted first), each asking the others for theirs
        (``request``; a node that only sends, such as a one-shot operator command, need
        not): the syncs to send before anything else (also after a bus-off)."""
        out = self._flush(timestamp)
        nodes = role_nodes(self.bus)
        for role, manager in self.managers.items():
            out.append(_message(auth_frame_id("FreshnessSync", nodes[role]),
                                manager.begin_trip(request=request), self.fd, timestamp))
        self._answer = False
        self.started = True
        return out

    def synced(self, role: str) -> bool:
        """Whether a trip of ``role`` has been accepted in this process."""
        remote = self._remotes.get(role)
        return remote is not None and self._rx_manager.engine_for(remote.node) is not None

    def flush(self, timestamp: float = 0.0) -> list[can.Message]:
        """The authenticators of the open windows that hold frames (before a stop)."""
        return self._flush(timestamp)

    def _flush(self, timestamp: float) -> list[can.Message]:
        # an open window is closed (its authenticator sent) before a new trip begins
        out = []
        for _, sender, fid in self._windows:
            if sender.frames:
                out.append(_message(fid, sender.authenticator(
                    self._rx_manager.tx_engine), self.fd, timestamp))
        return out

    # -- sending ------------------------------------------------------------------------
    def protect(self, frames: Iterable[can.Message]) -> list[can.Message]:
        """The frames to put on the bus for ``frames`` (in order), secured."""
        out: list[can.Message] = []
        if self._answer:
            out += self._answer_request(0.0)
        engine = self._rx_manager.tx_engine
        tx = self._tx
        fd = self.fd
        for msg in frames:
            entry = tx.get(msg.arbitration_id)
            if entry is None or msg.is_extended_id:
                out.append(msg)
                continue
            scheme, stream, data_id, pdu_id = entry
            payload = bytes(msg.data)
            if scheme is Scheme.WINDOW:
                stream.cover(data_id, payload)
                out.append(msg)
            elif scheme is Scheme.IN_FRAME:
                data = stream.secure(engine, payload)
                out.append(_message(msg.arbitration_id, data, fd, msg.timestamp))
            else:  # SEPARATE: the frame, then its cryptographic PDU
                out.append(msg)
                link = bytes((msg.arbitration_id >> 6,))
                out.append(_message(pdu_id, link + stream.trailer(engine, payload), fd,
                                    msg.timestamp))
        return out

    def end_period(self, timestamp: float = 0.0) -> list[can.Message]:
        """One control period done: every ``periods_per_window`` the authenticators."""
        self._period += 1
        if self._period < self.periods_per_window:
            return []
        self._period = 0
        engine = self._rx_manager.tx_engine
        return [_message(fid, sender.authenticator(engine), self.fd, timestamp)
                for _, sender, fid in self._windows]

    def _answer_request(self, timestamp: float) -> list[can.Message]:
        # another node restarted and asked: every role starts a trip of its own
        self._answer = False
        out = self._flush(timestamp)
        nodes = role_nodes(self.bus)
        for role, manager in self.managers.items():
            out.append(_message(auth_frame_id("FreshnessSync", nodes[role]),
                                manager.begin_trip(request=False), self.fd, timestamp))
        return out

    # -- receiving ----------------------------------------------------------------------
    def admit(self, msg: can.Message) -> can.Message | None:
        """The frame the contract's receiver should see for ``msg``, or None."""
        entry = self._rx.get(msg.arbitration_id)
        if entry is None or msg.is_extended_id:
            self.last_status = self.last_sender = None
            if msg.arbitration_id in self._own_ids:
                return None            # our own authentication frames (a loopback)
            return msg                 # not the contract's (a drive family's framing)
        kind, remote, spec = entry
        self.last_sender = remote.name
        counts = self.counts
        if kind == "window":
            window = remote.window
            status = window.observe(spec.data_id, bytes(msg.data))
            self.last_status = counted = status
            counts[counted] += 1
            if status is _PENDING:
                return msg
            self._event(status, remote, spec.name)
            return None
        if kind == "in_frame":
            spec, stream = spec
            verified = stream.verify(self._rx_manager.engine_for(remote.node),
                                     bytes(msg.data))
            status = verified.status
            self.last_status = counted = status
            counts[counted] += 1
            if status is _OK:
                return _message(msg.arbitration_id, verified.payload, self.fd,
                                msg.timestamp)
            self._event(status, remote, spec.name)
            return None
        if kind == "none":
            self.last_status = counted = _OK
            counts[counted] += 1
            return msg
        if kind == "separate":
            spec, held = spec
            if self._rx_manager.engine_for(remote.node) is None:
                self.last_status = counted = _UNAUTHENTICATED
                counts[counted] += 1
                self._event(_UNAUTHENTICATED, remote, spec.name)
                return None
            self.last_status = counted = held.hold(bytes(msg.data))
            counts[counted] += 1
            return None
        if kind == "pdu":
            data = bytes(msg.data)
            entry = spec.get(data[0]) if data else None
            if entry is None:
                self.last_status = counted = _UNAUTHENTICATED
                counts[counted] += 1
                self._event(_UNAUTHENTICATED, remote, f"AuthPdu_{remote.name}")
                return None
            held, fid = entry
            verified = held.release(self._rx_manager.engine_for(remote.node), data)
            self.last_status = counted = verified.status
            counts[counted] += 1
            if verified.status is _OK:
                return _message(fid, verified.payload, self.fd, msg.timestamp)
            self._event(verified.status, remote, f"AuthPdu_{remote.name}")
            return None
        if kind == "window_auth":
            result = remote.window.check(self._rx_manager.engine_for(remote.node),
                                         bytes(msg.data))
            self.last_status = counted = result.status
            counts[counted] += 1
            if result.status is not _OK:
                self._event(result.status, remote, f"AuthWindow_{remote.name}",
                            result.frames)
            return None
        # a freshness sync
        result = self._rx_manager.on_sync(remote.node, bytes(msg.data))
        self.last_status = counted = result.status
        counts[counted] += 1
        if result.status is _OK:
            if result.request:
                self._answer = True
        else:
            self._event(result.status, remote, f"FreshnessSync_{remote.name}")
        return None

    def _event(self, status: AuthStatus, remote: _Remote, name: str,
               frames: int = 0) -> None:
        self.events.append(AuthEvent(status, remote.name, name, frames,
                                     self._rx_manager.engine_for(remote.node) is not None))

    def frame_ids(self, kind: str) -> set[int]:
        """The received identifiers of one kind: ``sync``, ``window_auth`` (stream
        authenticators), ``pdu``, ``in_frame``, ``separate``, ``window``, ``none``."""
        return {fid for fid, entry in self._rx.items() if entry[0] == kind}

    def peek(self, msg: can.Message) -> bytes | None:
        """The authentic payload ``msg`` would have if it were admitted now, without
        admitting it (nothing changes): None when it would not verify. A ``Window``
        frame's payload is its data (it verifies only at its authenticator)."""
        entry = self._rx.get(msg.arbitration_id)
        if entry is None or msg.is_extended_id:
            return None
        kind, remote, spec = entry
        if kind in ("window", "none"):
            return bytes(msg.data)
        if kind != "in_frame":
            return None
        stream = spec[1]
        latest = stream.freshness.latest
        verified = stream.verify(self._rx_manager.engine_for(remote.node), bytes(msg.data))
        stream.freshness.latest = latest
        return verified.payload if verified.status is _OK else None

    def drain(self) -> list[AuthEvent]:
        """The events since the last call (and forget them)."""
        events, self.events = self.events, []
        return events

    def pending_answer(self) -> bool:
        """Whether a restarted node asked for new trips (sent with the next frames)."""
        return self._answer


def open_secure_node(roles: Sequence[str], bus: BusConfig, key_file: str | Path,
                     state_dir: str | Path, *, create: bool = False) -> SecureNode:
    """A :class:`SecureNode` from the key file and the freshness folder on disk.

    Raises :class:`~can_protocol.secoc.keys.KeyFileError` (a key file missing,
    unreadable, readable by others or malformed) or
    :class:`~can_protocol.secoc.store.FreshnessStateError` (no freshness file and not
    ``create``), each naming the file and never a key byte.
    """
    return SecureNode(roles, bus, load_key_file(key_file), state_dir, create=create)
