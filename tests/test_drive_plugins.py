"""A drive family defined here, outside the package, registered at run time and run
through the controller, the emulator, the console's drive panel, ``can-protocol
busload`` and ``hil-bench emulate``'s options, with no other change.

The ``dummy`` drives speak a framing of their own on 29-bit ids: per joint an enable
frame (1 byte), a torque command (float32, joint side) and a feedback frame (joint
angle and rate, float32, and a fault flag) at ``feedback_hz``.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import struct
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import can
import pytest

import can_protocol as cp
from can_protocol import families
from can_protocol.budget import busload
from can_protocol.cli import main as can_protocol_main
from firmware_py.config.drives import DrivesConfig
from firmware_py.config.typed import ConfigError, require
from firmware_py.drives.base import CommandFrame, DriveFamily, DriveHost, check_two_joints
from firmware_py.monitor.drives import DriveAdapter, DriveState, JointSink
from firmware_py.monitor.model import BusModel
from firmware_py.runtime.intake import receive_filters
from hil_bench.cli import main as bench_cli
from hil_bench.emulator.drive_faults import DriveFault
from hil_bench.emulator.drives import EmulatedDrives, EmulatorHost, contract_filters
from hil_bench.emulator.factory import emulator_receive_filters, parse_drive_faults
from hil_bench.hil.run import run_hil
from hil_bench.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "hil_bench" / "scenarios"
ENABLE, TORQUE, FEEDBACK = 0x1D00_0000, 0x1D10_0000, 0x1D20_0000
_F32 = struct.Struct("<f")
_FEEDBACK = struct.Struct("<ffB")


def _msg(base: int, node: int, data: bytes, now: float) -> can.Message:
    return can.Message(arbitration_id=base | node, data=data, is_extended_id=True,
                       timestamp=now)


# -- the controller side ---------------------------------------------------------------
@dataclass(frozen=True)
class DummyDrivesConfig(DrivesConfig):
    kind: str = "dummy"
    feedback_hz: float = 500.0

    def __post_init__(self) -> None:
        super().__post_init__()
        require(self.feedback_hz > 0.0, "feedback_hz", f"must be > 0, got {self.feedback_hz!r}")


class DummyDrives(DriveFamily):
    raw_extended = True

    @classmethod
    def check_config(cls, drives: DrivesConfig, config: Any) -> None:
        check_two_joints(drives)

    def __init__(self, drives: DummyDrivesConfig, config: Any, host: DriveHost) -> None:
        super().__init__(drives, config, host)
        self.check_config(drives, config)
        self.nodes = [j.node for j in drives.joints]
        self.joint_of = {FEEDBACK | n: k for k, n in enumerate(self.nodes)}
        self.raw_ids = frozenset(self.joint_of)
        self.enabled = False

    def handle_raw(self, msg: can.Message, now: float) -> None:
        q, dq, fault = _FEEDBACK.unpack(bytes(msg.data))
        k = self.joint_of[msg.arbitration_id]
        self.host.joint_sample(k, q, dq, now)
        if fault and self.host.state in ("armed", "running"):
            self.host.drive_fault(f"drive_fault:{self.nodes[k]}:TRIP", self.nodes[k])

    def _enable(self, on: bool, now: float) -> list[can.Message]:
        self.enabled = on
        return [_msg(ENABLE, n, bytes((on,)), now) for n in self.nodes]

    def command(self, command: cp.ArmCommand, now: float) -> list[can.Message]:
        if command == cp.ArmCommand.ARM:
            return self._enable(True, now)
        if command == cp.ArmCommand.DISARM:
            return self._enable(False, now)
        return []

    def supervise(self, now: float, before: str, state: str) -> list[can.Message]:
        if self.enabled and self.host.state in ("fault", "estop"):
            return self._enable(False, now)
        return []

    def torque_frames(self, tau: list[float], running: bool, now: float) -> list[can.Message]:
        return [_msg(TORQUE, n, _F32.pack(t if running else 0.0), now)
                for n, t in zip(self.nodes, tau, strict=True)]

    def shutdown_frames(self, now: float) -> list[can.Message]:
        return self.torque_frames([0.0, 0.0], False, now) + self._enable(False, now)

    @classmethod
    def command_frames(cls, drives: DrivesConfig) -> tuple[CommandFrame, ...]:
        return tuple(CommandFrame(f"dummy_{j.node}", TORQUE | j.node, True)
                     for j in drives.joints)

    @classmethod
    def receive_ids(cls, drives: DrivesConfig, bus: cp.BusConfig) -> list[int]:
        return [FEEDBACK | j.node for j in drives.joints]


# -- the emulated drives ---------------------------------------------------------------
class DummyFault(DriveFault):
    KINDS: ClassVar[tuple[str, ...]] = ("trip",)


class DummyDrive:
    def __init__(self) -> None:
        self.state = "idle"
        self.torque = 0.0
        self.tripped = False
        self.watchdog_deadline = math.inf
        self.last_command = -math.inf
        self.tripped_at: float | None = None

    def step(self, now: float, dt: float) -> float:
        return self.torque if self.state == "closed_loop" else 0.0

    def applied(self) -> float:
        return self.step(0.0, 0.0)


class DummyEmulatedDrives(EmulatedDrives):
    fault_type = DummyFault
    label = "dummy drive"

    def __init__(self, scenario: Any, host: EmulatorHost, **_: Any) -> None:
        super().__init__(scenario, host)
        drives = self.two_joints(scenario, "dummy")
        self.nodes = tuple(j.node for j in drives.joints)
        self.drives = [DummyDrive() for _ in self.nodes]
        self.models = self.drives
        self.by_id = {base | n: (base, d) for n, d in zip(self.nodes, self.drives, strict=True)
                      for base in (ENABLE, TORQUE)}
        self.held = True
        self.encoder_period = 1.0 / drives.feedback_hz
        self.set_faults([DummyFault("trip", self.nodes[0], 0.3)], "dummy", "the nodes")

    def raw_handler(self) -> Callable[[can.Message, float], bool] | None:
        return self._handle

    def _handle(self, msg: can.Message, now: float) -> bool:
        if not msg.is_extended_id or msg.arbitration_id not in self.by_id:
            return False
        base, d = self.by_id[msg.arbitration_id]
        if base == ENABLE:
            d.state = "closed_loop" if msg.data[0] and not d.tripped else "idle"
            self.host.maybe_release(now)
        elif d.state == "closed_loop":
            d.torque = _F32.unpack(bytes(msg.data))[0]
            d.last_command = now
            self.host.command_taken()
        return True

    def before_advance(self, now: float) -> list[can.Message]:
        self.inject(now)
        return []

    def start_fault(self, fault: DriveFault, now: float) -> None:
        d = self.drives[self.nodes.index(fault.node)]
        d.tripped, d.state = True, "idle"

    def encoder_frames(self, t: float, out: list[can.Message]) -> None:
        y = self.host.plant_y
        for k, (n, d) in enumerate(zip(self.nodes, self.drives, strict=True)):
            out.append(_msg(FEEDBACK, n, _FEEDBACK.pack(y[9 + k], y[11 + k], d.tripped), t))

    def fine_limits(self) -> tuple[Sequence[float] | float, Sequence[float] | float, float]:
        return 1.0, 1.0, 0.0

    @classmethod
    def receive_filters(cls, scenario: Any) -> list[dict[str, int]]:
        return contract_filters(scenario) + [
            {"can_id": base | j.node, "can_mask": 0x1FFFFFFF, "extended": True}
            for j in scenario.drives.joints for base in (ENABLE, TORQUE)]


# -- the console's panel and the bus-load schedule ------------------------------------
class DummyPanel(DriveAdapter):
    family = "dummy"
    raw_extended = True

    def __init__(self, bus: cp.BusConfig, drives: DrivesConfig | None, sink: JointSink) -> None:
        super().__init__(bus, drives, sink)
        if drives is None or not drives.joints:
            raise ValueError("the dummy drive panel needs the [drives] table")
        nodes = [j.node for j in drives.joints]
        self.of = {base | n: (base, k) for k, n in enumerate(nodes)
                   for base in (FEEDBACK, TORQUE, ENABLE)}
        self.raw_ids = frozenset(self.of)
        self.drives = [DriveState(f"dummy {k} (node {n})") for k, n in enumerate(nodes)]

    def on_raw(self, msg: can.Message, t: float) -> None:
        base, k = self.of[msg.arbitration_id]
        if base == ENABLE:
            self.drives[k].command = "enable" if msg.data[0] else "disable"
            return
        if base == TORQUE:
            self.sink.torque_commanded(k, _F32.unpack(bytes(msg.data))[0], t)
            return
        q, _, fault = _FEEDBACK.unpack(bytes(msg.data))
        self._set(self.drives[k], t, "TRIPPED" if fault else "OK", "TRIP" if fault else "",
                  bool(fault))
        self.sink.joint_angle(k, q, t)


class DummySchedule:
    def add_arguments(self, group: Any) -> None:
        group.add_argument("--dummy-feedback-hz", type=float, default=500.0)

    def busload(self, args: Any) -> dict[str, Any]:
        result = busload(args.rate, args.schedule, cp.BusConfig(bitrate=args.bitrate))
        result.update(drives="dummy", feedback_hz=args.dummy_feedback_hz)
        return result


ENTRY = families.FamilyEntry("dummy", DummyDrives, DummyDrivesConfig, DummyEmulatedDrives,
                             DummyPanel, DummySchedule())


@pytest.fixture
def dummy() -> Iterator[families.FamilyEntry]:
    families.register(ENTRY)
    try:
        yield ENTRY
    finally:
        families.unregister("dummy")


DRIVES_TABLE = """
[drives]
kind = "dummy"
feedback_hz = 500.0

[[drives.joints]]
node = 5

[[drives.joints]]
node = 6
"""


def _scenario(tmp_path: Path) -> Any:
    path = tmp_path / "hil_demo_dummy.toml"
    path.write_text((SCENARIOS / "hil_demo.toml").read_text() + DRIVES_TABLE)
    return load_scenario(path)


def test_the_family_is_known_only_while_registered(dummy, tmp_path: Path) -> None:
    assert "dummy" in families.names()
    sc = _scenario(tmp_path)
    assert isinstance(sc.drives, DummyDrivesConfig) and sc.drives.feedback_hz == 500.0
    families.unregister("dummy")
    with pytest.raises(ConfigError, match="drives.kind: 'dummy' is not one of"):
        _scenario(tmp_path)


def test_its_schema_is_validated_on_load(dummy, tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text((SCENARIOS / "hil_demo.toml").read_text()
                    + DRIVES_TABLE.replace("500.0", "-1.0"))
    with pytest.raises(ConfigError, match="drives.feedback_hz: must be > 0"):
        load_scenario(path)
    path.write_text((SCENARIOS / "hil_demo.toml").read_text()
                    + DRIVES_TABLE.replace("feedback_hz", "firmware"))
    with pytest.raises(ConfigError, match="drives.firmware: unknown key"):
        load_scenario(path)


def test_controller_and_emulator_run_it_closed_loop_to_a_drive_fault(dummy,
                                                                      tmp_path: Path) -> None:
    sc = _scenario(tmp_path)
    res = run_hil(sc, duration_s=0.6, keep_frames=True)
    emu = res.emulator
    assert isinstance(emu.drives, DummyEmulatedDrives)
    assert emu.t_release is not None and emu.commands > 50
    torques = [(m.timestamp, _F32.unpack(bytes(m.data))[0]) for m in res.frames
               if m.is_extended_id and m.arbitration_id & ~0xFF == TORQUE]
    assert any(abs(t) > 1e-3 for _, t in torques)
    # the pendulum moved under the dummy drives' torques
    assert max(abs(float(x)) for x in emu.plant.y[9:13]) > 1e-3
    # the injected trip reaches the controller as the drive's own fault: zero torque
    # from the next period and both drives disabled
    t_inject = emu.drives.injected_at[5]
    assert res.final_state == "fault"
    assert all(t == 0.0 for ts, t in torques if ts > t_inject + 2 * sc.runtime.period_s)
    disabled = [m for m in res.frames if m.is_extended_id
                and m.arbitration_id & ~0xFF == ENABLE and m.data[0] == 0]
    assert {m.arbitration_id & 0xFF for m in disabled} == {5, 6}
    assert all(d.state == "idle" for d in emu.drives.drives)


def test_receive_filters_come_from_the_family(dummy, tmp_path: Path) -> None:
    sc = _scenario(tmp_path)
    ctrl = receive_filters(cp.BusConfig(), sc.drives)
    assert {(f["can_id"], f["extended"]) for f in ctrl} >= {(FEEDBACK | 5, True),
                                                             (FEEDBACK | 6, True)}
    emu = emulator_receive_filters(sc)
    assert {(f["can_id"], f["extended"]) for f in emu} >= {(TORQUE | 5, True),
                                                            (ENABLE | 6, True)}


def test_the_console_shows_its_panel(dummy, tmp_path: Path) -> None:
    sc = _scenario(tmp_path)
    res = run_hil(sc, duration_s=0.4, keep_frames=True)
    model = BusModel(sc.controller.bus, sc.controller.drives)
    for m in res.frames:
        model.feed(m, m.timestamp)
    s = model.snapshot(res.frames[-1].timestamp)
    assert s.drives_family == "dummy"
    assert [(d.name, d.state, d.faulted, d.command) for d in s.drives] == [
        ("dummy 0 (node 5)", "TRIPPED", True, "disable"),
        ("dummy 1 (node 6)", "OK", False, "disable")]
    assert s.other_ids == 0


def test_busload_takes_its_schedule_and_options(dummy) -> None:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = can_protocol_main(["busload", "--drives", "dummy", "--dummy-feedback-hz", "250"])
    assert code == 0
    result = json.loads(out.getvalue())
    assert result["drives"] == "dummy" and result["feedback_hz"] == 250.0
    assert result["worst_case_load"] == busload(500.0)["worst_case_load"]


def test_emulate_takes_its_drive_faults(dummy, tmp_path: Path) -> None:
    sc = _scenario(tmp_path)
    assert parse_drive_faults(sc, ["trip:5:0.1"], "--dummy-fault") == [
        DummyFault("trip", 5, 0.1)]
    with pytest.raises(ConfigError, match="KIND one of \\['trip'\\]"):
        parse_drive_faults(sc, ["melt:5"], "--dummy-fault")
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = bench_cli.main(["emulate", "--config", str(SCENARIOS / "hil_demo.toml"),
                               "--interface", "virtual", "--channel", "x",
                               "--dummy-fault", "trip:5"])
    assert code == 2 and "not dummy" in err.getvalue()


def test_an_entry_point_adds_a_family(monkeypatch: pytest.MonkeyPatch) -> None:
    from importlib.metadata import EntryPoint

    from firmware_py.drives import family_class
    ep = EntryPoint("dummy", "tests.test_drive_plugins:ENTRY", families.ENTRY_POINT_GROUP)
    monkeypatch.setattr(families, "entry_points",
                        lambda group: [ep] if group == families.ENTRY_POINT_GROUP else [])
    monkeypatch.setattr(families, "_plugins", None)
    assert "dummy" in families.names()
    assert family_class("dummy").__name__ == "DummyDrives"
    bad = EntryPoint("dummy", "tests.test_drive_plugins:DRIVES_TABLE", families.ENTRY_POINT_GROUP)
    monkeypatch.setattr(families, "entry_points", lambda group: [bad])
    monkeypatch.setattr(families, "_plugins", None)
    with pytest.raises(families.UnknownFamily, match="not a FamilyEntry"):
        families.names()
    monkeypatch.setattr(families, "_plugins", None)


@pytest.mark.parametrize("name", sorted(families.BUILTIN))
def test_every_part_of_a_shipped_family_resolves_and_agrees_on_fd(name: str) -> None:
    entry = families.entry(name)
    controller, panel = entry.load("controller"), entry.load("panel")
    assert issubclass(controller, DriveFamily) and issubclass(panel, DriveAdapter)
    assert issubclass(entry.load("config"), DrivesConfig)
    assert issubclass(entry.load("emulator"), EmulatedDrives)
    assert callable(entry.load("budget").busload)
    assert controller.fd == panel.fd == entry.fd
    assert entry.load("config")().kind == name
