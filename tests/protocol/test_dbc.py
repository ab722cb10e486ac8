"""The DBC file: cantools loads and dumps it, its meaning survives a round trip, and every
signal carries a unit, a range and a comment; identifiers follow the priority rule."""

from __future__ import annotations

import subprocess
import sys

import cantools
import pytest

import can_protocol as cp
from can_protocol.ids import PRIORITY_CLASSES


def test_cantools_dump_succeeds():
    out = subprocess.run([sys.executable, "-m", "cantools", "dump", str(cp.DBC_PATH)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "TorqueCmd_M0" in out.stdout and "ImuGyro" in out.stdout


def _meaning(database):
    """Everything that matters about the DBC, independent of formatting."""
    messages = {}
    for m in database.messages:
        signals = {}
        for s in m.signals:
            signals[s.name] = (s.start, s.length, s.byte_order, s.is_signed, s.conversion.scale,
                               s.conversion.offset, s.minimum, s.maximum, s.unit, s.comment,
                               dict(s.choices or {}) and {int(k): str(v)
                                                          for k, v in s.choices.items()},
                               sorted(s.receivers))
        messages[m.name] = (m.frame_id, m.length, m.is_extended_frame, m.cycle_time,
                            sorted(m.senders), m.comment, signals)
    return messages


def test_semantic_round_trip(db):
    again = cantools.database.load_string(db.as_dbc_string(), database_format="dbc")
    assert _meaning(again) == _meaning(db)
    assert [n.name for n in again.nodes] == [n.name for n in db.nodes]


def test_every_signal_documented_with_range(db):
    for m in db.messages:
        assert m.comment, m.name
        for s in m.signals:
            assert s.comment, f"{m.name}.{s.name}"
            assert s.minimum is not None and s.maximum is not None, f"{m.name}.{s.name}"
            if s.conversion.scale != 1 or s.name == "VirtualTime":
                assert s.unit, f"{m.name}.{s.name} has a physical scale but no unit"


def test_classic_frames_only(db):
    for m in db.messages:
        assert not m.is_extended_frame and not m.is_fd and m.length <= 8 and m.frame_id <= 0x7FF


def test_ids_follow_priority_classes(db):
    rank = {f: i for i, (_, fs) in enumerate(PRIORITY_CLASSES) for f in fs}
    ordered = sorted(db.messages, key=lambda m: m.frame_id)
    ranks = [rank[cp.split_frame_id(cp.BusConfig(), m.frame_id)[0]] for m in ordered]
    assert ranks == sorted(ranks)
    assert ordered[0].name.startswith("EStop")
    assert cp.priority_violations(cp.BusConfig()) == []


def test_node_major_layout_breaks_priority_and_round_trips():
    cfg = cp.BusConfig(layout="node_major")
    assert cp.priority_violations(cfg)  # documented: the ODrive order cannot keep it
    for function, node, fid in cp.id_table(cfg):
        assert fid == node << 5 | int(function)
        assert cp.split_frame_id(cfg, fid) == (function, node)


def test_data_ids_unique_and_equal_dbc_attribute(db):
    ids = [cp.data_id(f, n) for f, n, _ in cp.id_table(cp.BusConfig())]
    assert len(ids) == len(set(ids))
    for m in db.messages:
        function, node = cp.split_frame_id(cp.BusConfig(), m.frame_id)
        assert m.dbc.attributes["E2EDataID"].value == cp.data_id(function, node)


def test_cycle_times_match_the_busload_schedule(db):
    from can_protocol.budget import EVENT_ALLOWANCE_HZ, schedule

    rates = {f: rate for f, _, rate in schedule(500.0, "hil")}
    for m in db.messages:
        function, _ = cp.split_frame_id(cp.BusConfig(), m.frame_id)
        if function in EVENT_ALLOWANCE_HZ:
            assert not m.cycle_time  # event frames
        else:
            assert m.cycle_time == round(1000.0 / rates[function]), m.name


def _variant(old: str, new: str, nth: int = 1):
    text = cp.DBC_PATH.read_text()
    at = -1
    for _ in range(nth):
        at = text.index(old, at + 1)
    return cantools.database.load_string(text[:at] + new + text[at + len(old):],
                                         database_format="dbc")


def test_import_check_rejects_instances_with_different_layouts():
    import pytest

    from can_protocol.dbc import layouts

    line = " SG_ Torque : 16|16@1- (0.001,0)"
    bad = _variant(line, " SG_ Torque : 16|16@1- (0.002,0)", nth=2)  # TorqueCmd_M1 only
    with pytest.raises(ValueError, match="TorqueCmd_M1: layout differs"):
        layouts(bad)
    with pytest.raises(ValueError, match="Mode.*value table"):
        layouts(_variant('1 "TORQUE"', '1 "TORQUE_FF"'))


def test_import_check_rejects_range_ends_that_round_outside():
    import math

    import pytest

    from can_protocol.dbc import _check_edges

    _check_edges("Angle", 16, True, 0.0004, 0, -12.5, 12.5)
    with pytest.raises(ValueError, match="range end"):  # 12.5 rounds up past the range
        _check_edges("Angle", 16, True, 2 * math.pi / 16384, 0, -12.5, 12.5)
    with pytest.raises(ValueError, match="range end"):  # raw overflow of the bit width
        _check_edges("Torque", 16, True, 0.001, 0, -40, 40)


def test_rendered_dbc_for_other_node_ids_decodes_their_frames(tmp_path, capsys):
    from can_protocol.cli import main

    cfg = cp.BusConfig(controller=17, motors=(18, 19), imu=20, bench=21)
    out = tmp_path / "other.dbc"
    assert main(["dbc", "--controller", "17", "--motors", "18", "19", "--imu", "20",
                 "--bench", "21", "-o", str(out)]) == 0
    other = cantools.database.load_file(str(out))
    assert sorted(m.frame_id for m in other.messages) == sorted(f for *_, f in cp.id_table(cfg))
    msg = cp.Sender(cfg, own_node=cfg.bench).encoder(18, 0.5, -1.0)
    decoded = other.decode_message(msg.arbitration_id, msg.data)
    assert other.get_message_by_frame_id(msg.arbitration_id).name == "Encoder_M0"
    assert decoded["Angle"] == cp.Receiver(cfg).decode(msg).angle_rad
    m0 = other.get_message_by_name("Encoder_M0")
    assert m0.dbc.attributes["E2EDataID"].value == cp.data_id(cp.Function.ENCODER, 18)
    assert "node id 18" in m0.comment
    # the default rendering means the same as the shipped file
    assert main(["dbc"]) == 0
    same = cantools.database.load_string(capsys.readouterr().out, database_format="dbc")
    assert _meaning(same) == _meaning(cp.load_database())
    assert main(["dbc", "--imu", "18"]) == 2  # collides with motor 0 in the low 4 bits


def test_lockstep_signals_are_byte_aligned_words(db):
    """Step and StepDone keep the E2E header and put their values in whole 16/32-bit
    words (no shifts in the decoders); StepIndex is 16 bits, VirtualTime a 32-bit count
    of microseconds (71.6 min)."""
    step, done = db.get_message_by_name("Step"), db.get_message_by_name("StepDone")
    layout = {s.name: (s.start, s.length, s.is_signed) for s in step.signals}
    assert layout == {"E2E_CRC": (0, 8, False), "E2E_Counter": (8, 4, False),
                      "StepIndex": (16, 16, False), "VirtualTime": (32, 32, False)}
    vt = step.get_signal_by_name("VirtualTime")
    assert (vt.conversion.scale, vt.unit, vt.minimum, vt.maximum) == (1, "us", 0, 2**32 - 1)
    assert {s.name: (s.start, s.length) for s in done.signals}["StepIndex"] == (16, 16)
    for message in (step, done):
        for s in message.signals:
            if s.name not in ("E2E_CRC", "E2E_Counter", "Status"):
                assert s.start % 16 == 0 and s.length in (16, 32), (message.name, s.name)


def test_step_virtual_time_full_range_round_trip():
    tx, rx = cp.Sender(cp.BusConfig(), own_node=5), cp.Receiver(cp.BusConfig())
    for k, t_us in ((0, 0), (65535, 2**32 - 1), (70_000, 600_000_000)):
        step = rx.decode(tx.step(k, t_us))
        assert (step.step_index, step.virtual_time_us) == (k % 65536, t_us)
    with pytest.raises(cp.EncodeError, match="VirtualTime"):
        tx.step(1, 2**32)


def test_holding_is_a_controller_state_cantools_reads():
    """HOLDING (7, sphere-1.4): cantools decodes the controller's frame by name, and the
    enum equals the DBC's value table."""
    db = cp.load_database()
    msg = db.get_message_by_name("ControllerStatus")
    tx = cp.Sender(cp.BusConfig(), own_node=cp.BusConfig().controller)
    frame = tx.controller_status(cp.ControllerState.HOLDING, cp.FaultReason.NONE)
    decoded = msg.decode(bytes(frame.data))
    assert str(decoded["State"]) == "HOLDING" and str(decoded["FaultReason"]) == "NONE"
    assert cp.Receiver(cp.BusConfig()).decode(frame).state is cp.ControllerState.HOLDING
    table = {int(k): str(v) for k, v in msg.get_signal_by_name("State").choices.items()}
    assert table == {s.value: s.name for s in cp.ControllerState}
    assert db.version == "sphere-1.4"
