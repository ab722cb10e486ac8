"""Authentication between the programs: ``firmware-py run`` against ``hil-bench emulate``
(lock-step, kernel filters on, python-can's virtual bus) with an ``[auth]`` table, the
operator tools' secured commands, and the start-up refusals."""

from __future__ import annotations

import os
from pathlib import Path

import can
import pytest

import can_protocol as cp
from can_protocol.secoc import AuthStatus, generate_key_file
from can_protocol.secoc.node import SecureNode
from firmware_py import cli as firmware_cli
from firmware_py.runtime.operator import operator_node, send_command, send_setpoints
from hil_bench.cli import main as bench_cli
from hil_bench.hil.run import run_hil, torque_frames
from hil_bench.hil.setup import default_scenario
from hil_bench.trace.auth_status import auth_statuses
from hil_bench.trace.readers import read_trace
from tests.cli_pair import run_cli_pair


def _config(tmp_path: Path, key: Path, create: bool = True) -> Path:
    path = tmp_path / "hil_demo_auth.toml"
    assert bench_cli.main(["demo", "--dump-config", str(path)]) == 0
    path.write_text(path.read_text() + f'\n[auth]\nenabled = true\nkey_file = "{key}"\n'
                    f'state_dir = "{tmp_path / "fresh"}"\ncreate_state = {str(create).lower()}\n')
    return path


def test_the_two_processes_authenticate_and_track_as_the_in_process_run(tmp_path):
    key = tmp_path / "bus.key"
    generate_key_file(key)
    ctrl_log, emu_log = run_cli_pair(_config(tmp_path, key), "auth-pair", tmp_path)
    recorded = torque_frames(list(can.LogReader(str(emu_log))))
    reference = torque_frames(run_hil(default_scenario(), duration_s=0.4,
                                      keep_frames=True).frames)
    assert len(recorded) >= 400
    # the torque frames (covered by the controller's window, not changed by it) are the
    # unauthenticated run's, bit for bit
    assert recorded[:len(reference)] == reference[:len(recorded)]
    trace = read_trace(emu_log)
    statuses = auth_statuses(trace, cp.secoc.load_key_file(key))
    assert statuses.key_matches
    assert statuses.counts["ok"] > 1500
    assert set(statuses.counts) <= {"ok", "pending", "unauthenticated"}
    # unverifiable only what the recording holds before the controller's first sync in it
    # (the emulator's recorder may start after the controller's first hello)
    first_sync = int((trace.arbitration_id == 0x441).argmax())
    assert all(s != "unauthenticated" for s in statuses.statuses[first_sync:])


@pytest.mark.parametrize("problem", ["missing", "readable-by-others", "no-freshness"])
def test_a_controller_configured_for_authentication_refuses_to_start(tmp_path, capsys,
                                                                     problem):
    key = tmp_path / "bus.key"
    if problem != "missing":
        generate_key_file(key)
    if problem == "readable-by-others":
        os.chmod(key, 0o644)
    config = _config(tmp_path, key, create=problem != "no-freshness")
    code = firmware_cli.main(["run", "--config", str(config), "--interface", "virtual",
                              "--channel", "auth-refused", "--lockstep"])
    err = capsys.readouterr().err
    assert code == 2
    assert "authentication" in err
    assert (str(key) if problem != "no-freshness" else "Controller.json") in err
    assert "Traceback" not in err


class _ListBus:
    def __init__(self) -> None:
        self.sent: list[can.Message] = []

    def send(self, msg: can.Message) -> None:
        self.sent.append(msg)


def _controller(tmp_path: Path, key: Path) -> SecureNode:
    return SecureNode(["Controller"], cp.BusConfig(), cp.secoc.load_key_file(key),
                      tmp_path / "ctrl", create=True)


def _admit_all(node: SecureNode, frames: list[can.Message]) -> list:
    rx = cp.Receiver(cp.BusConfig())
    out = []
    for m in frames:
        plain = node.admit(m)
        if plain is not None and plain.arbitration_id < 0x3C0:
            out.append(rx.decode(plain))
    return out


def test_operator_commands_verify_and_a_replay_of_them_does_not(tmp_path):
    key = tmp_path / "bus.key"
    generate_key_file(key)
    ctrl = _controller(tmp_path, key)
    first, second = _ListBus(), _ListBus()
    send_command(first, "release", state_file=tmp_path / "c.json",
                 auth=operator_node(key, tmp_path / "op"))
    # a second invocation (a new process) starts a trip of its own from the same folder
    send_command(second, "arm", state_file=tmp_path / "c.json",
                 auth=operator_node(key, tmp_path / "op"))
    got = _admit_all(ctrl, first.sent + second.sent)
    assert [v.command for v in got] == [cp.ArmCommand.RELEASE_ESTOP, cp.ArmCommand.ARM]
    assert _admit_all(ctrl, first.sent + second.sent) == []      # replayed: refused
    statuses = {e.status for e in ctrl.drain()}
    assert statuses <= {AuthStatus.STALE, AuthStatus.UNAUTHENTICATED}


def test_operator_setpoints_carry_their_cryptographic_pdu(tmp_path):
    key = tmp_path / "bus.key"
    generate_key_file(key)
    ctrl = _controller(tmp_path, key)
    bus = _ListBus()
    n = send_setpoints(bus, 0.2, 0.0, 0.2, state_file=tmp_path / "c.json",
                       auth=operator_node(key, tmp_path / "op"), sleep=lambda s: None)
    got = _admit_all(ctrl, bus.sent)
    assert len(got) == n and all(isinstance(v, cp.Setpoint) for v in got)
    forged = _ListBus()
    send_setpoints(forged, 0.5, 0.0, 0.2, state_file=tmp_path / "c2.json",
                   sleep=lambda s: None)
    assert _admit_all(ctrl, forged.sent) == []
