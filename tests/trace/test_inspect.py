"""Decode (vs cantools), CSV export, summary (rates, gaps, E2E, bus load), plot."""

from __future__ import annotations

import csv
import random
from pathlib import Path

import can
import numpy as np
import pytest

import can_protocol as cp
from hil_bench.trace.decode import decode_trace, load_dbc, signal_series, write_csv
from hil_bench.trace.frames import Trace
from hil_bench.trace.plot import plot_signals
from hil_bench.trace.readers import read_trace
from hil_bench.trace.summary import frame_bits, protocol_e2e_checker, summarize

DB = load_dbc()
DATA = Path(__file__).resolve().parents[1] / "data" / "traces"


def test_vectorised_decode_equals_cantools_for_random_frames_of_every_message() -> None:
    rng = random.Random(7)
    msgs = []
    for i in range(4000):
        m = rng.choice(DB.messages)
        msgs.append(can.Message(timestamp=i * 1e-4, arbitration_id=m.frame_id,
                                is_extended_id=False,
                                data=bytes(rng.randrange(256) for _ in range(m.length))))
    trace = Trace.from_messages(msgs)
    decoded = decode_trace(trace, DB)
    assert len(decoded) == len(DB.messages)
    checked = 0
    for name, dm in decoded.items():
        message = DB.get_message_by_name(name)
        for k, row in enumerate(dm.rows):
            expected = message.decode(trace.payload(int(row)), decode_choices=False)
            for sig, value in expected.items():
                assert dm.signals[sig][k] == value, (name, sig)
                checked += 1
    assert checked > 15000


def test_short_frames_decode_to_nan_and_unknown_ids_are_left_out() -> None:
    trace = Trace.from_messages([
        can.Message(arbitration_id=0x042, is_extended_id=False, data=b"\x01\x02"),
        can.Message(arbitration_id=0x7FF, is_extended_id=False, data=b"\x00")])
    decoded = decode_trace(trace, DB)
    assert list(decoded) == ["TorqueCmd_M0"]
    assert np.isnan(decoded["TorqueCmd_M0"].signals["Torque"][0])


def test_csv_has_one_row_per_decoded_frame_with_its_own_columns(tmp_path: Path) -> None:
    trace = read_trace(DATA / "python_can.log")
    decoded = decode_trace(trace, DB)
    out = tmp_path / "d.csv"
    rows = write_csv(trace, decoded, out)
    with out.open() as f:
        table = list(csv.DictReader(f))
    assert rows == len(table) == 10  # the extended and the remote frame are not in the DBC
    first = table[0]
    assert first["message"] == "Encoder_M0" and first["id"] == "0x0C2"
    assert float(first["Encoder_M0.Angle"]) == pytest.approx(0.2)  # the sample's q1 [rad]
    assert float(first["Encoder_M0.Velocity"]) == pytest.approx(1.5)
    assert first["ImuGyro.GyroX"] == ""
    assert table[5]["direction"] == "tx"
    # step 5000 at 10 s (sphere-1.2 layout; read as 1.1 the same bytes give other numbers)
    step = table[4]
    assert step["message"] == "Step" and step["Encoder_M0.Angle"] == ""
    assert float(step["Step.StepIndex"]) == 5000 and float(step["Step.VirtualTime"]) == 1e7
    assert float(table[7]["StepDone.StepIndex"]) == 5000


def test_signal_lookup_by_short_and_full_name() -> None:
    decoded = decode_trace(read_trace(DATA / "candump_L.log"), DB)
    label, t, v, unit = signal_series(decoded, "VirtualTime")
    assert label == "Step.VirtualTime" and unit == "us" and v.tolist() == [10_000_000, 10_002_000]
    assert signal_series(decoded, "Step.StepIndex")[2].tolist() == [5000, 5001]
    assert signal_series(decoded, "GyroX")[2].tolist() == pytest.approx([0.0495, 0.0517])
    label, t, v, unit = signal_series(decoded, "GyroX")
    assert label == "ImuGyro.GyroX" and unit == "rad/s" and t.size == v.size == 2
    with pytest.raises(KeyError, match="ambiguous"):
        signal_series(decoded, "Torque")
    with pytest.raises(KeyError, match="no signal"):
        signal_series(decoded, "Nope.X")


def _periodic_trace(gap_at: int | None = None) -> Trace:
    tx = cp.Sender(cp.BusConfig(), own_node=cp.BusConfig().bench)
    msgs = []
    for k in range(500):
        if gap_at is not None and gap_at <= k < gap_at + 5:
            continue  # 5 periods lost
        msgs.append(tx.encoder(2, 0.1, 0.0, timestamp=10.0 + 0.002 * k))
    return Trace.from_messages(msgs)


def test_summary_rates_gaps_and_load_of_a_500_hz_stream() -> None:
    s = summarize(_periodic_trace(gap_at=100), DB)
    (enc,) = s.ids
    assert enc.name == "Encoder_M0" and enc.count == 495
    assert enc.cycle_s == pytest.approx(0.002) and enc.median_period_s == pytest.approx(0.002)
    assert enc.gaps == 1 and enc.max_gap_s == pytest.approx(0.012)
    assert enc.max_gap_at_s == pytest.approx(10.0 + 0.002 * 99)
    bits = 47 + 8 * 6  # 11-bit ID, 6 bytes
    assert s.load == pytest.approx(495 * bits / (s.span_s * 1e6))
    assert s.load_worst_stuffed > s.load
    assert s.span_s == pytest.approx(0.998)


def test_frame_bits_follow_the_can_frame_layout() -> None:
    trace = Trace.from_messages([
        can.Message(arbitration_id=1, is_extended_id=False, data=bytes(8)),
        can.Message(arbitration_id=1, is_extended_id=True, data=bytes(0)),
        can.Message(arbitration_id=1, is_extended_id=False, is_remote_frame=True, dlc=4)])
    plain, stuffed = frame_bits(trace)
    assert plain.tolist() == [111, 67, 47]
    assert stuffed.tolist() == [111 + (34 + 64 - 1) // 4, 67 + (54 - 1) // 4, 47 + (34 - 1) // 4]


def test_summary_counts_e2e_rejections_by_reason() -> None:
    tx = cp.Sender(cp.BusConfig(), own_node=cp.BusConfig().bench)
    msgs = [tx.encoder(2, 0.1, 0.0, timestamp=0.002 * k) for k in range(20)]
    bad = msgs[5]
    msgs[5] = can.Message(arbitration_id=bad.arbitration_id, is_extended_id=False,
                          timestamp=bad.timestamp, data=bytes([bad.data[0] ^ 0xFF])
                          + bytes(bad.data[1:]))
    msgs.insert(10, msgs[9])  # a repeated frame: same counter
    check = protocol_e2e_checker()
    assert check is not None
    s = summarize(Trace.from_messages(msgs), DB, e2e_check=check)
    assert s.e2e_rejections == {"counter_repeat": 1, "crc": 1}


def test_sample_summary_counts_unknown_ids_errors_and_issues() -> None:
    s = summarize(read_trace(DATA / "corrupt.log"), DB)
    assert (s.frames, s.parse_issues) == (3, 5)
    assert s.first_issues[0].startswith("line 2: truncated")
    s = summarize(read_trace(DATA / "candump_L.log"), DB, e2e_check=protocol_e2e_checker())
    assert s.error_frames == 1 and s.unknown_ids == 4  # 12345678, 2 x 123 remote, 2A1 FD
    assert s.e2e_rejections == {}  # written by the protocol's encoder: CRCs and counters hold
    s = summarize(read_trace(DATA / "candump_default.txt"), DB)
    assert s.span_s is None and s.load is None


def test_plot_writes_a_png(tmp_path: Path) -> None:
    decoded = decode_trace(read_trace(DATA / "candump_L.log"), DB)
    path = plot_signals(decoded, ["TorqueCmd_M0.Torque", "TorqueCmd_M1.Torque", "GyroX"],
                        tmp_path / "p.png", title="sample")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match="no signals"):
        plot_signals(decoded, [], tmp_path / "q.png")


def test_summary_of_a_recorded_lockstep_run(lockstep_trace: tuple[Path, Path]) -> None:
    trace_path, _ = lockstep_trace
    s = summarize(read_trace(trace_path), DB, e2e_check=protocol_e2e_checker())
    assert s.e2e_rejections == {} and s.unknown_ids == 0 and s.parse_issues == 0
    by_name = {x.name: x for x in s.ids}
    for name in ("TorqueCmd_M0", "TorqueCmd_M1", "Encoder_M0", "ImuGyro", "Step", "StepDone"):
        assert by_name[name].rate_hz == pytest.approx(500.0, rel=1e-3), name
        assert by_name[name].gaps == 0 and by_name[name].max_gap_s == pytest.approx(0.002)
    assert by_name["TorqueCmd_M0"].sender == "Controller"
    assert 0.2 < s.load < 0.5  # about 8 frames per 2 ms period at 1 Mbit/s
