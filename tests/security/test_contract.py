"""The authentication contract in the DBC: cantools reads the attributes, the frames'
layout is what it was without them, the added frames decode, and the table says what
docs/protocol.md decides."""

from __future__ import annotations

import re

import cantools
import pytest

import can_protocol as cp
from can_protocol.secoc import Scheme, auth_table, window_periods
from can_protocol.secoc.contract import AUTH_FUNCTIONS, load_secoc_database


def _layout(db):
    return {m.name: (m.frame_id, m.length, m.is_fd, m.is_extended_frame, tuple(
        (s.name, s.start, s.length, s.byte_order, s.is_signed, s.conversion.scale,
         s.conversion.offset, s.minimum, s.maximum) for s in m.signals)) for m in db.messages}


def test_cantools_reads_the_attributes() -> None:
    db = cantools.database.load_file(str(cp.DBC_PATH))
    arm = db.get_message_by_name("ArmCmd_Controller").dbc.attributes
    assert arm["SecOCMacBits"].value == 24 and arm["SecOCFreshnessBits"].value == 8
    assert arm["SecOCClassic"].definition.choices[arm["SecOCClassic"].value] == "InFrame"
    assert arm["SecOCDataID"].value == 0x81
    assert db.dbc.attributes["SecOCWindowPeriods"].value == window_periods() == 6


def test_the_attributes_change_no_frame_layout() -> None:
    text = cp.DBC_PATH.read_text()
    plain = "\n".join(line for line in text.splitlines() if "SecOC" not in line)
    assert len(plain) < len(text)
    without = cantools.database.load_string(plain, database_format="dbc", strict=True)
    assert _layout(cp.load_database()) == _layout(without)
    assert cp.dbc.layouts(cp.load_database()) == cp.dbc.layouts(without)


def test_rendered_dbc_for_other_node_ids_keeps_the_attributes() -> None:
    cfg = cp.BusConfig(controller=17, motors=(18, 19), imu=20, bench=21)
    other = cantools.database.load_string(cp.render_dbc(cfg), database_format="dbc")
    moved = {fid: spec._replace(frame_id=fid, data_id=fid) for fid, spec in zip(
        [m.frame_id for m in other.messages], auth_table().values(), strict=True)}
    assert auth_table(other) == moved
    assert auth_table(other)[0xD2].name == "Encoder_M0"           # function 3, node 18
    assert cp.render_dbc(cp.BusConfig()) and auth_table(cantools.database.load_string(
        cp.render_dbc(cp.BusConfig()), database_format="dbc")) == auth_table()


def test_what_is_authenticated() -> None:
    classic, fd = auth_table(), auth_table(fd=True)
    by_name = {s.name: s for s in classic.values()}
    assert {n for n, s in by_name.items() if not s.authenticated} == {
        "EStop_Controller", "EStop_Bench"}
    assert all(by_name[n].scheme is Scheme.IN_FRAME
               for n in ("ArmCmd_Controller", "ArmCmd_M0", "ArmCmd_M1"))
    assert all(by_name[n].scheme is Scheme.SEPARATE
               for n in ("Setpoint", "TargetPoint", "PositionFix"))
    window = {n for n, s in by_name.items() if s.scheme is Scheme.WINDOW}
    assert {"TorqueCmd_M0", "TorqueCmd_M1", "Encoder_M0", "ImuGyro", "ImuAccel", "Step",
            "StepDone"} <= window
    for spec in classic.values():
        assert spec.dlc + spec.trailer_bytes <= 8 and spec.data_id == spec.frame_id
        if spec.authenticated:
            assert (spec.mac_bits, spec.fv_bits) == (24, 8)
    for spec in fd.values():
        assert spec.scheme is (Scheme.NONE if spec.name.startswith("EStop")
                               else Scheme.IN_FRAME)
        if spec.authenticated:
            assert (spec.mac_bits, spec.fv_bits, spec.trailer_bytes) == (64, 8, 9)


def test_a_dbc_without_a_mac_length_is_refused() -> None:
    text = cp.DBC_PATH.read_text().replace('BA_ "SecOCMacBits" BO_ 129 24;',
                                           'BA_ "SecOCMacBits" BO_ 129 8;')
    bad = cantools.database.load_string(text, database_format="dbc")
    with pytest.raises(ValueError, match="ArmCmd_Controller: a MAC of 8 bits"):
        auth_table(bad)


def test_the_added_frames() -> None:
    db = load_secoc_database()
    names = {m.name: m for m in db.messages}
    contract = {m.frame_id for m in cp.load_database().messages}
    for m in db.messages:
        kind = re.match(r"(\w+?)_", m.name).group(1)
        assert m.frame_id >> 6 == AUTH_FUNCTIONS[kind] and m.frame_id not in contract
        assert m.frame_id > max(contract)  # below every frame of the contract in priority
        assert m.comment and m.dbc.attributes["SecOCDataID"].value == m.frame_id
    assert names["AuthWindow_Imu"].decode(bytes((7, 0xAB, 0xCD, 0xEF))) == {
        "Freshness": 7, "Mac": 0xABCDEF}
    sync = names["FreshnessSync_Bench"].decode(bytes((0x11, 3, 0, 0, 0xDE, 0xAD, 0xBE, 0xEF)))
    assert sync == {"KeyId": 1, "Request": 1, "Trip": 3, "Mac": 0xDEADBEEF}
    assert {n.split("_", 1)[1] for n in names if n.startswith("AuthPdu")} == {
        "Bench", "Localizer"}


def test_the_shipped_window_length_is_read_once(monkeypatch) -> None:
    """Each secure node asks for the window's length; the shipped DBC is loaded for it
    once per process, and a database given is read as it is."""
    import can_protocol.secoc.contract as contract

    contract._shipped_window_periods.cache_clear()
    loads = []
    real = contract.load_database

    def counting():
        loads.append(1)
        return real()

    monkeypatch.setattr(contract, "load_database", counting)
    assert [window_periods() for _ in range(3)] == [6, 6, 6]
    assert len(loads) == 1
    db = real()
    db.dbc.attributes["SecOCWindowPeriods"].value = 4
    assert window_periods(db) == 4 and window_periods() == 6
    contract._shipped_window_periods.cache_clear()
