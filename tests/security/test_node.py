"""SecureNode: one process's secured frames in and out (can_protocol/secoc/node.py), the
``[auth]`` table, ``can-protocol busload --auth``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import can_protocol as cp
from can_protocol.cli import main as protocol_cli
from can_protocol.secoc import AuthStatus, generate_key_file, load_key_file
from can_protocol.secoc.node import SecureNode, auth_frame_id
from firmware_py.config.auth import AuthConfig
from firmware_py.config.typed import ConfigError

BENCH_ROLES = ("Bench", "MotorCtrl0", "MotorCtrl1", "Imu", "Localizer")


def _pair(tmp_path: Path, fd: bool = False, key: Path | None = None):
    key = key or tmp_path / "bus.key"
    if not key.exists():
        generate_key_file(key)
    bus = cp.BusConfig(fd=fd)
    ring = load_key_file(key)
    ctrl = SecureNode(["Controller"], bus, ring, tmp_path / "ctrl", create=True)
    bench = SecureNode(BENCH_ROLES, bus, ring, tmp_path / "bench", create=True)
    return bus, ctrl, bench


def _through(node: SecureNode, frames) -> list:
    rx = cp.Receiver(node.bus)
    out = []
    for m in frames:
        plain = node.admit(m)
        if plain is not None:
            out.append(rx.decode(plain))
    return out


def _period(bus, bench: SecureNode, tx: cp.Sender, k: int):
    frames = [tx.imu_gyro(0.1, 0.2, 0.3), tx.imu_accel(0.0, 0.0, -9.81),
              tx.encoder(bus.motors[0], 0.1, 0.0), tx.step(k, k * 2000)]
    return bench.protect(frames) + bench.end_period()


@pytest.mark.parametrize("fd", [False, True], ids=["classic", "fd"])
def test_a_bench_and_a_controller_exchange_verified_frames(tmp_path, fd):
    bus, ctrl, bench = _pair(tmp_path, fd)
    tx = cp.Sender(bus, own_node=bus.bench)
    assert _through(ctrl, bench.start()) == []            # syncs only
    got = []
    for k in range(12):
        got += _through(ctrl, _period(bus, bench, tx, k))
    assert [type(v).__name__ for v in got[:4]] == ["ImuGyro", "ImuAccel", "Encoder", "Step"]
    assert len(got) == 48
    assert ctrl.drain() == []
    counts = ctrl.counts
    assert counts[AuthStatus.BAD_MAC] == counts[AuthStatus.STALE] == 0
    # classic: the windows verified 2 x 4 x 6 covered frames; CAN FD: 48 MACs
    assert counts[AuthStatus.OK] >= (48 if fd else 4)


def test_frames_before_the_senders_sync_are_refused_not_used(tmp_path):
    bus, ctrl, bench = _pair(tmp_path)
    tx = cp.Sender(bus, own_node=bus.bench)
    bench.start()                                          # its syncs never reach ctrl
    assert _through(ctrl, _period(bus, bench, tx, 0)) == []
    events = ctrl.drain()
    assert events and all(not e.synced for e in events)
    assert {e.status for e in events} == {AuthStatus.UNAUTHENTICATED}


def test_a_restarted_bench_resynchronises_and_its_old_frames_are_stale(tmp_path):
    bus, ctrl, bench = _pair(tmp_path)
    tx = cp.Sender(bus, own_node=bus.bench)
    _through(ctrl, bench.start())
    old = [m for k in range(6) for m in _period(bus, bench, tx, k)]    # one whole window
    assert len(_through(ctrl, old)) == 24 and ctrl.drain() == []
    # the bench restarts: a new process from the same freshness folder
    again = SecureNode(BENCH_ROLES, bus, load_key_file(tmp_path / "bus.key"),
                       tmp_path / "bench")
    _through(ctrl, again.start())
    assert ctrl.synced("Bench")
    for k in range(6):
        assert len(_through(ctrl, _period(bus, again, tx, 6 + k))) == 4
    # yesterday's (the old process's) frames replayed now: no window of theirs verifies
    ctrl.drain()
    _through(ctrl, old)
    assert any(e.message.startswith("AuthWindow_") for e in ctrl.drain())


def test_a_request_is_answered_with_new_trips_and_an_open_window_closed_first(tmp_path):
    bus, ctrl, bench = _pair(tmp_path)
    ctx = cp.Sender(bus, own_node=bus.controller)
    _through(bench, ctrl.start())
    _through(ctrl, bench.start())                          # request: ctrl must answer
    assert ctrl.pending_answer()
    out = ctrl.protect(ctx.torque_cmds(bus.motors, [0.1, 0.2]))
    ids = [m.arbitration_id for m in out]
    sync = auth_frame_id("FreshnessSync", bus.controller)
    assert sync in ids and ids.index(sync) < ids.index(cp.frame_id(bus, cp.Function.TORQUE_CMD,
                                                                   bus.motors[0]))
    assert not ctrl.pending_answer()
    assert len(_through(bench, out + ctrl.end_period())) >= 2


def test_a_node_without_its_freshness_file_does_not_start(tmp_path):
    from can_protocol.secoc import FreshnessStateError

    generate_key_file(tmp_path / "bus.key")
    with pytest.raises(FreshnessStateError, match="Controller.json"):
        SecureNode(["Controller"], cp.BusConfig(), load_key_file(tmp_path / "bus.key"),
                   tmp_path / "missing")


def test_the_auth_table_names_its_key_file():
    with pytest.raises(ConfigError, match="key_file"):
        AuthConfig(enabled=True)
    assert AuthConfig(enabled=True, key_file="/k.json").state_path == Path("/k.json.fresh")


def test_authentication_needs_the_function_major_layout(tmp_path):
    generate_key_file(tmp_path / "bus.key")
    with pytest.raises(ValueError, match="function_major"):
        SecureNode(["Controller"], cp.BusConfig(layout="node_major"),
                   load_key_file(tmp_path / "bus.key"), tmp_path / "s", create=True)


def test_busload_reports_the_authenticated_schedule(capsys):
    assert protocol_cli(["busload", "--auth"]) == 0
    classic = json.loads(capsys.readouterr().out)
    assert protocol_cli(["busload", "--auth", "--fd"]) == 0
    fd = json.loads(capsys.readouterr().out)
    assert classic["worst_case_load"] <= 0.55 and classic["fits_budget"]
    assert classic["unauthenticated_load"] < classic["worst_case_load"]
    assert fd["worst_case_load"] <= 0.50
    assert classic["safe_state_latency_s"] <= 0.020
    assert classic["torque_wcrt_s"] > 0
    assert protocol_cli(["busload", "--auth", "--drives", "odrive"]) == 2
    assert "--auth" in capsys.readouterr().err


def test_a_bus_off_starts_a_new_trip_of_the_controller(tmp_path):
    from firmware_py.runtime.core import ControllerCore
    from hil_bench.hil.setup import default_scenario

    generate_key_file(tmp_path / "bus.key")
    bus = cp.BusConfig()
    node = SecureNode(["Controller"], bus, load_key_file(tmp_path / "bus.key"),
                      tmp_path / "ctrl", create=True)
    core = ControllerCore(default_scenario().controller, auth=node)
    sync = auth_frame_id("FreshnessSync", bus.controller)

    def trips(frames):
        return [int.from_bytes(bytes(m.data[1:4]), "little") for m in frames
                if m.arbitration_id == sync]

    assert trips(core.tick(0.0)) == [1]          # the first frames start the trip
    assert trips(core.tick(0.002)) == []
    core.report_bus_error("bus_error", 0.003)
    assert trips(core.tick(0.004)) == [2]        # after a bus-off: a new trip, persisted
    assert core.state == "fault" and core.fault_reason == "bus_error:bus_error"
    assert json.loads((tmp_path / "ctrl" / "Controller.json").read_text())["own_trip"] == 2
