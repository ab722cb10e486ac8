"""The frame-to-channel conversion on its own (no file, no server): integrity status of
damaged frames, the controller's faults as logs, and the drive families' frames."""

from __future__ import annotations

import json
import math

import can
import pytest
from foxglove.messages import LogLevel

import can_protocol as cp
import can_protocol.moteus as mo
import can_protocol.odrive as od
from firmware_py.config.drives import JointDrive
from firmware_py.drives.moteus.config import MoteusDrivesConfig, MoteusJoint
from firmware_py.drives.odrive.config import ODriveDrivesConfig
from firmware_py.foxglove import topics as tp
from firmware_py.foxglove.convert import BusChannels
from tests.foxglove_io.helpers import decode_well_known


def _by_topic(outs: list) -> dict[str, list]:
    found: dict[str, list] = {}
    for out in outs:
        msg = out.message
        if isinstance(msg, bytes):
            msg = json.loads(msg)
        elif not isinstance(msg, dict):
            msg = decode_well_known(msg)
        found.setdefault(out.topic, []).append(msg)
    return found


def test_a_damaged_frame_is_decoded_with_its_reject_reason_and_logged_once() -> None:
    bus = cp.BusConfig()
    tx = cp.Sender(bus, own_node=bus.motors[0])
    ch = BusChannels(bus)
    good = tx.encoder(bus.motors[0], 0.5, -1.0)
    good.timestamp = 0.0
    row = _by_topic(ch.feed(good))[tp.message_topic("Encoder_M0")][0]
    assert (row["integrity"], row["accepted"], row["Angle"]) == ("ok", True, 0.5)
    bad = tx.encoder(bus.motors[0], 0.25, 0.0)
    data = bytearray(bad.data)
    data[0] ^= 0xFF                               # the CRC byte
    for k in range(3):
        msg = can.Message(arbitration_id=bad.arbitration_id, data=bytes(data),
                          is_extended_id=False, timestamp=0.01 + k * 0.002)
        got = _by_topic(ch.feed(msg))
        row = got[tp.message_topic("Encoder_M0")][0]
        assert (row["integrity"], row["accepted"], row["Angle"]) == ("crc", False, 0.25)
        assert tp.JOINTS not in got and tp.TF not in got      # not taken as a reading
        logs = got.get(tp.LOG, [])
        assert [m.message for m in logs] == (["Encoder_M0 rejected: crc"] if k == 0 else [])


def test_a_controller_fault_is_an_error_log_with_its_reason() -> None:
    bus = cp.BusConfig()
    tx = cp.Sender(bus, own_node=bus.controller)
    ch = BusChannels(bus)
    logs = []
    for t, state, reason, detail in ((0.0, cp.ControllerState.RUNNING, cp.FaultReason.NONE, 0),
                                     (0.1, cp.ControllerState.RUNNING, cp.FaultReason.NONE, 0),
                                     (0.2, cp.ControllerState.FAULT,
                                      cp.FaultReason.SENSOR_STALE, int(cp.Function.IMU_GYRO))):
        msg = tx.controller_status(state, reason, detail, 0, 0)
        msg.timestamp = t
        logs += _by_topic(ch.feed(msg)).get(tp.LOG, [])
    assert [(m.level, m.message) for m in logs] == [
        (LogLevel.Info.value, "controller RUNNING"),
        (LogLevel.Error.value, "controller FAULT: SENSOR_STALE (IMU_GYRO)")]


def test_odrive_frames_are_decoded_with_the_rendered_cansimple_dbc() -> None:
    drives = ODriveDrivesConfig(joints=(JointDrive(node=10, gear_ratio=9.0),
                                        JointDrive(node=11, gear_ratio=9.0)))
    ch = BusChannels(drives=drives)
    assert tp.message_topic("Axis11_Heartbeat") in ch.specs
    hb = od.CODECS["0.6"][od.Cmd.HEARTBEAT]
    enc = od.CODECS["0.6"][od.Cmd.GET_ENCODER_ESTIMATES]
    got = _by_topic(ch.feed(od.message(11, od.Cmd.HEARTBEAT, hb.encode(
        od.WATCHDOG_BIT["0.6"], od.AxisState.IDLE, 0, 0), timestamp=0.0)))
    row = got[tp.message_topic("Axis11_Heartbeat")][0]
    assert row["Axis_Error"] == od.WATCHDOG_BIT["0.6"] and row["integrity"] == "ok"
    assert ch.specs[tp.message_topic("Axis11_Heartbeat")].schema_name == "odrive.Axis11_Heartbeat"
    ch.feed(od.message(10, od.Cmd.GET_ENCODER_ESTIMATES, enc.encode(0.9, 0.0), timestamp=0.01))
    got = _by_topic(ch.feed(od.message(11, od.Cmd.GET_ENCODER_ESTIMATES, enc.encode(-0.9, 0.0),
                                       timestamp=0.012)))
    joints = got[tp.JOINTS][0]
    # 0.9 motor turns through 1:9 are 0.1 joint turns
    assert joints["q1"] == pytest.approx(0.2 * math.pi) and joints["q2"] == pytest.approx(
        -0.2 * math.pi)
    assert got[tp.message_topic("Axis11_Get_Encoder_Estimates")][0]["Pos_Estimate"] == \
        pytest.approx(-0.9)
    assert len(got[tp.TF]) == 1


def test_moteus_replies_by_name_on_their_joint_channel() -> None:
    drives = MoteusDrivesConfig(host_id=0, joints=(MoteusJoint(node=1, gear_ratio=9.0),
                                                   MoteusJoint(node=3, gear_ratio=9.0)))
    ch = BusChannels(drives=drives)
    reply = mo.message(mo.arbitration_id(0, 3), mo.reply_data(mo.State(
        mo.Mode.FAULT, 0.5, 1.5, 0.2, 38)), timestamp=0.0)
    got = _by_topic(ch.feed(reply))
    row = got[f"{tp.MOTEUS}1/reply"][0]
    assert (row["mode"], row["fault"], row["position"]) == ("FAULT", "OVER_TEMPERATURE", 0.5)
    assert got[tp.RAW][0]["extended"] and got[tp.RAW][0]["is_fd"]
