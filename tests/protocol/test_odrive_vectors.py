"""ODrive CANSimple test vectors written by hand from the documented layouts
(docs/drives.md, DRIVES.md §1): id = node << 5 | cmd, little-endian, float32 IEEE.

Each vector is checked against the generated codec and against cantools reading the
project's ODrive DBC; neither is used to write the expected bytes.
"""

from __future__ import annotations

import math

import cantools
import pytest

import can_protocol.odrive as od
from can_protocol.errors import EncodeError

# (firmware, node, DBC message name, signals, expected id, expected payload hex)
VECTORS = [
    ("0.6", 1, "Set_Input_Torque", {"Input_Torque": 1.5}, 0x02E, "0000c03f"),
    ("0.6", 2, "Set_Input_Torque", {"Input_Torque": -0.25}, 0x04E, "000080be"),
    ("0.6", 3, "Set_Axis_State", {"Axis_Requested_State": 8}, 0x067, "08000000"),
    ("0.6", 3, "Set_Axis_State", {"Axis_Requested_State": 1}, 0x067, "01000000"),
    ("0.6", 5, "Set_Controller_Mode", {"Control_Mode": 1, "Input_Mode": 1}, 0x0AB,
     "0100000001000000"),
    ("0.6", 0, "Heartbeat", {"Axis_Error": 0x20, "Axis_State": 1, "Procedure_Result": 0,
                             "Trajectory_Done_Flag": 1}, 0x001, "2000000001000100"),
    ("0.6", 2, "Heartbeat", {"Axis_Error": 0x01000000, "Axis_State": 1, "Procedure_Result": 0,
                             "Trajectory_Done_Flag": 0}, 0x041, "0000000101000000"),
    ("0.6", 1, "Heartbeat", {"Axis_Error": 0, "Axis_State": 8, "Procedure_Result": 1,
                             "Trajectory_Done_Flag": 0}, 0x021, "0000000008010000"),
    ("0.6", 2, "Get_Encoder_Estimates", {"Pos_Estimate": 2.0, "Vel_Estimate": -1.0}, 0x049,
     "00000040000080bf"),
    ("0.6", 4, "Set_Input_Pos", {"Input_Pos": 0.5, "Vel_FF": 1.0, "Torque_FF": -0.5}, 0x08C,
     "0000003fe8030cfe"),
    ("0.6", 1, "Get_Version", {"Protocol_Version": 2, "Hw_Version_Major": 4,
                               "Hw_Version_Minor": 4, "Hw_Version_Variant": 58,
                               "Fw_Version_Major": 0, "Fw_Version_Minor": 6,
                               "Fw_Version_Revision": 10, "Fw_Version_Unreleased": 0},
     0x020, "0204043a00060a00"),
    ("0.6", 1, "Clear_Errors", {"Identify": 0}, 0x038, "00"),
    ("0.6", 1, "Estop", {}, 0x022, ""),
    ("0.6", 6, "Get_Error", {"Active_Errors": 0x200, "Disarm_Reason": 0x2000}, 0x0C3,
     "0002000000200000"),
    ("0.6", 1, "Get_Bus_Voltage_Current", {"Bus_Voltage": 24.0, "Bus_Current": 0.5}, 0x037,
     "0000c0410000003f"),
    ("0.5", 0, "Heartbeat", {"Axis_Error": 0x800, "Axis_State": 8, "Motor_Error_Flag": 1,
                             "Encoder_Error_Flag": 0, "Controller_Error_Flag": 0,
                             "Trajectory_Done_Flag": 1}, 0x001, "0008000008010080"),
    ("0.5", 1, "Set_Input_Torque", {"Input_Torque": 1.5}, 0x02E, "0000c03f"),
    ("0.5", 1, "Clear_Errors", {}, 0x038, ""),
]


def _codec(fw: str, name: str):
    return next(c for c in od.CODECS[fw].values() if c.name == name)


@pytest.mark.parametrize(("fw", "node", "name", "signals", "fid", "payload"), VECTORS)
def test_vector_against_codec(fw, node, name, signals, fid, payload):
    codec = _codec(fw, name)
    assert od.odrive_frame_id(node, codec.cmd) == fid
    assert od.split_id(fid) == (node, codec.cmd)
    values = [signals[s] for s in _dbc_order(fw, name)]
    assert codec.encode(*values).hex() == payload
    decoded = codec.decode(bytes.fromhex(payload))
    assert list(decoded) == pytest.approx(values, rel=0, abs=1e-12)


@pytest.mark.parametrize(("fw", "node", "name", "signals", "fid", "payload"), VECTORS)
def test_vector_against_cantools(fw, node, name, signals, fid, payload):
    db = cantools.database.load_file(str(od.DBC_PATHS[fw]))
    msg = db.get_message_by_frame_id(fid & 0x1F)
    assert msg.name == f"Axis0_{name}"
    assert msg.length == len(bytes.fromhex(payload))
    assert msg.encode(signals).hex() == payload
    decoded = msg.decode(bytes.fromhex(payload), decode_choices=False)
    for key, value in signals.items():
        assert math.isclose(decoded[key], value, abs_tol=1e-12), key


def _dbc_order(fw: str, name: str) -> list[str]:
    db = cantools.database.load_file(str(od.DBC_PATHS[fw]))
    msg = db.get_message_by_name(f"Axis0_{name}")
    return [s.name for s in sorted(msg.signals, key=lambda s: s.start)]


def test_short_frames_read_missing_bytes_as_zero():
    # the official ROS node sends Set_Axis_State and Clear_Errors shorter than 8 bytes
    assert _codec("0.6", "Clear_Errors").decode(b"").identify == 0
    assert _codec("0.6", "Set_Axis_State").decode(b"\x08").axis_requested_state == 8
    assert _codec("0.6", "Heartbeat").decode(b"\x20\x00\x00\x00\x01").axis_state == 1


def test_every_dbc_message_round_trips_through_cantools():
    for fw, path in od.DBC_PATHS.items():
        db = cantools.database.load_file(str(path))
        for msg in db.messages:
            codec = od.CODECS[fw][msg.frame_id]
            values = {s.name: (0.75 if s.is_float else (s.maximum or 1) // 2 if s.scale == 1
                               else 0.5) for s in msg.signals}
            ours = codec.encode(*[values[s] for s in _dbc_order(fw, codec.name)])
            assert ours == msg.encode(values), (fw, msg.name)


def test_out_of_range_integer_is_an_encode_error():
    with pytest.raises(EncodeError, match="Axis_Requested_State"):
        _codec("0.6", "Set_Axis_State").encode(-1)


def test_error_names_per_firmware_line():
    assert od.error_names(0x20 | 0x01000000) == ["DRV_FAULT", "WATCHDOG_TIMER_EXPIRED"]
    assert od.error_names(0x800, "0.5") == ["WATCHDOG_TIMER_EXPIRED"]
    assert od.error_names(0x800, "0.6") == ["DC_BUS_OVER_REGEN_CURRENT"]


def test_rendered_dbc_for_other_nodes_decodes_the_vectors():
    for fw, node, name, signals, fid, payload in VECTORS:
        if node == 0 or not signals:
            continue
        db = cantools.database.load_string(od.render_odrive_dbc([node], fw))
        msg = db.get_message_by_frame_id(fid)
        assert msg.name == f"Axis{node}_{name}"
        decoded = msg.decode(bytes.fromhex(payload), decode_choices=False)
        assert all(math.isclose(decoded[k], v, abs_tol=1e-12) for k, v in signals.items())
    with pytest.raises(ValueError):
        od.render_odrive_dbc([64])
