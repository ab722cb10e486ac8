"""Readers: candump's formats, python-can's (and the ASC lines its reader passes over),
corrupt lines; the samples' protocol frames decoded in the current layout."""

from __future__ import annotations

import gzip
import time
from pathlib import Path

import can
import numpy as np
import pytest

import can_protocol as cp
from can_protocol.recording import open_recorder
from hil_bench.trace import candump, fastlog
from hil_bench.trace.candump import read_candump_lines, read_candump_text
from hil_bench.trace.frames import (
    DIR_RX,
    DIR_TX,
    DIR_UNKNOWN,
    FLAG_BRS,
    FLAG_ERROR,
    FLAG_EXTENDED,
    FLAG_FD,
    FLAG_REMOTE,
)
from hil_bench.trace.readers import TraceFormatError, read_trace

DATA = Path(__file__).resolve().parents[1] / "data" / "traces"
BASE = 1702540800.0
BENCH, M0 = cp.BusConfig().bench, cp.BusConfig().motors[0]


def _sphere_1_1_step(payload: bytes) -> tuple[int, int]:
    """(StepIndex, VirtualTime) as the sphere-1.1 layout (12|16, 28|36) read a Step."""
    raw = int.from_bytes(payload, "little")
    return (raw >> 12) & 0xFFFF, raw >> 28


def _check_steps(payloads: list[bytes], first: int = 5000) -> None:
    """The samples' steps are k = 5000, 5001, ... at virtual time k * 2 ms, in the
    current layout (StepIndex 16|16, VirtualTime 32|32) with a valid CRC."""
    for n, payload in enumerate(payloads):
        k = first + n
        assert cp.decode_step(BENCH, payload) == cp.Step(BENCH, n, k, 2000 * k)
        assert _sphere_1_1_step(payload) != (k, 2000 * k)  # a 1.1 frame would not pass


def test_candump_L_sample_every_kind_of_frame() -> None:
    tr = read_trace(DATA / "candump_L.log")
    assert len(tr) == 22 and not tr.issues and tr.format == "candump-log"
    assert tr.channels == ("vcan0",)
    assert int(tr.arbitration_id[0]) == 0x0C2
    assert cp.decode_encoder(M0, tr.payload(0)) == cp.Encoder(M0, 0, 0.2, 1.5)
    assert [int(x) for x in tr.arbitration_id[[4, 12]]] == [0x1C5, 0x1C5]
    _check_steps([tr.payload(4), tr.payload(12)])
    assert cp.decode_step_done(cp.BusConfig().controller, tr.payload(15)).step_index == 5001
    assert tr.t[5] == pytest.approx(BASE + 0.000902, abs=1e-7)
    assert (tr.direction == DIR_UNKNOWN).all()  # candump -L does not say
    ext = 17
    assert int(tr.arbitration_id[ext]) == 0x12345678 and tr.flags[ext] & FLAG_EXTENDED
    assert tr.flags[18] & FLAG_REMOTE and tr.dlc[18] == 0 and tr.length[18] == 0
    assert tr.flags[19] & FLAG_REMOTE and tr.dlc[19] == 4
    fd = 20
    assert tr.flags[fd] & FLAG_FD and tr.flags[fd] & FLAG_BRS and tr.length[fd] == 12
    assert tr.payload(fd) == bytes(range(12))
    assert tr.flags[21] & FLAG_ERROR and int(tr.arbitration_id[21]) == 0x80


def test_candump_L_matches_python_can_reader_on_the_classic_frames() -> None:
    ours = read_trace(DATA / "candump_L.log")
    theirs = list(can.CanutilsLogReader(str(DATA / "candump_L.log")))
    assert len(theirs) == len(ours)
    for i, msg in enumerate(theirs):
        if msg.is_error_frame:
            assert ours.flags[i] & FLAG_ERROR
            continue
        assert int(ours.arbitration_id[i]) == msg.arbitration_id
        assert ours.payload(i) == bytes(msg.data or b"")
        assert ours.t[i] == msg.timestamp
        assert bool(ours.flags[i] & FLAG_FD) == msg.is_fd


def test_log_file_of_two_interfaces_with_padding_and_dropcount() -> None:
    tr = read_trace(DATA / "candump_l_two_interfaces.log")
    assert len(tr) == 5 and not tr.issues  # the DROPCOUNT line is not a frame
    assert [tr.channels[c] for c in tr.channel] == ["can0", "vcan0", "can0", "can0", "vcan0"]


def test_default_format_without_timestamps_and_with_sff_indent() -> None:
    tr = read_trace(DATA / "candump_default.txt")
    assert len(tr) == 7 and not tr.issues and not tr.has_timestamps
    assert np.isnan(tr.t).all()
    assert [int(x) for x in tr.arbitration_id] == [0x0C2, 0x0C3, 0x104, 0x042, 0x123,
                                                   0x12345678, 0x043]
    assert tr.flags[4] & FLAG_REMOTE and tr.dlc[4] == 0
    assert tr.flags[5] & FLAG_EXTENDED and tr.payload(5) == bytes.fromhex("DEADBEEF")
    assert tr.payload(6) == bytes.fromhex("2512F6FF")


def test_absolute_stamps_ascii_column_and_error_detail_lines() -> None:
    tr = read_trace(DATA / "candump_ta_ascii.txt")
    assert len(tr) == 6 and not tr.issues  # the tab-indented -e detail line is skipped
    assert tr.t[0] == BASE and tr.t[5] == pytest.approx(BASE + 0.005)
    assert tr.payload(2) == bytes.fromhex("3C50140010FFF0FF")
    assert tr.flags[4] & FLAG_ERROR


def test_delta_stamps_are_summed_and_x_direction_is_kept() -> None:
    tr = read_trace(DATA / "candump_td_x.txt")
    assert len(tr) == 6 and not tr.issues
    assert tr.t.tolist() == pytest.approx([0.0, 0.000105, 0.00023, 0.000902, 0.00101, 0.00112])
    assert tr.direction.tolist() == [DIR_RX, DIR_RX, DIR_RX, DIR_TX, DIR_TX, DIR_RX]
    assert tr.flags[5] & FLAG_FD and tr.length[5] == 12


def test_zero_based_stamps_stay_as_they_are() -> None:
    tr = read_trace(DATA / "candump_tz.txt")
    assert tr.t.tolist() == pytest.approx([0.0, 0.000105, 0.00023, 0.002])
    forced = read_trace(DATA / "candump_tz.txt", timestamps="delta")
    assert forced.t[-1] == pytest.approx(0.002335)


def test_date_stamps_are_local_time() -> None:
    tr = read_trace(DATA / "candump_tA.txt")
    expected = time.mktime(time.strptime("2023-12-14 08:00:00", "%Y-%m-%d %H:%M:%S"))
    assert tr.t[0] == pytest.approx(expected) and tr.t[2] - tr.t[0] == pytest.approx(1.25)


def test_corrupt_lines_are_reported_by_number_and_the_rest_is_read() -> None:
    tr = read_trace(DATA / "corrupt.log")
    assert [(x.line, x.reason) for x in tr.issues] == [
        (2, "truncated"), (3, "unrecognised"), (5, "dlc"), (6, "bad_hex"), (7, "truncated")]
    assert [int(x) for x in tr.arbitration_id] == [0x0C2, 0x104, 0x042]
    assert "line 3: unrecognised" in str(tr.issues[1])


def test_a_truncated_last_line_is_reported_and_the_frames_before_are_kept() -> None:
    tr = read_trace(DATA / "truncated_tail.log")
    assert len(tr) == 1 and [(x.line, x.reason) for x in tr.issues] == [(2, "truncated")]


@pytest.mark.parametrize("suffix", [".asc", ".blf", ".csv", ".log"])
def test_python_can_written_samples_hold_the_same_frames(suffix: str) -> None:
    tr = read_trace(DATA / f"python_can{suffix}")
    assert len(tr) == 12 and not tr.issues
    ids = [int(x) for x in tr.arbitration_id]
    assert ids[:10] == [0x0C2, 0x0C3, 0x104, 0x144, 0x1C5, 0x042, 0x043, 0x201, 0x0C2, 0x0C3]
    assert ids[10] == 0x12345678 and tr.flags[10] & FLAG_EXTENDED
    assert tr.flags[11] & FLAG_REMOTE
    assert cp.decode_torque_cmd(M0, tr.payload(5)).torque_nm == pytest.approx(0.35)
    _check_steps([tr.payload(4)])
    assert cp.decode_step_done(cp.BusConfig().controller, tr.payload(7)).step_index == 5000
    assert cp.decode_encoder(M0, tr.payload(8)) == pytest.approx(cp.Encoder(M0, 1, 0.2032, 1.5))
    if suffix != ".csv":
        assert tr.direction[5:8].tolist() == [DIR_TX] * 3
    offset = tr.t - tr.t[0]
    assert offset[9] == pytest.approx(0.002104, abs=2e-6)


def test_gzip_and_unknown_files(tmp_path: Path) -> None:
    packed = tmp_path / "run.log.gz"
    packed.write_bytes(gzip.compress((DATA / "candump_L.log").read_bytes()))
    assert len(read_trace(packed)) == 22
    with pytest.raises(TraceFormatError, match="no such trace file"):
        read_trace(tmp_path / "absent.log")


def test_lines_from_memory_and_bad_timestamp_mode() -> None:
    tr = read_candump_lines(["(0.5) can0 7FF#", "(0.6) can0 000#00 T"])
    assert len(tr) == 2 and tr.length[0] == 0 and tr.direction[1] == DIR_TX
    with pytest.raises(ValueError, match="timestamps"):
        read_candump_lines([], timestamps="sometimes")


@pytest.mark.parametrize("chunk", [1 << 22, 997], ids=["one-piece", "many-pieces"])
def test_fast_path_for_clean_log_files_equals_the_line_by_line_path(
        tmp_path: Path, chunk: int, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(candump, "_CHUNK_CHARS", chunk)
    monkeypatch.setattr(fastlog, "_PIECE_BYTES", chunk)

    path = tmp_path / "clean.log"
    rng = np.random.default_rng(3)
    with open_recorder(path) as rec:
        for i in range(500):
            n = int(rng.integers(0, 9))
            rec.on_message_received(can.Message(
                timestamp=1e9 + i * 1e-3, arbitration_id=int(rng.integers(0, 0x800)),
                is_extended_id=bool(i % 7 == 0), data=rng.integers(0, 256, n).astype(
                    np.uint8).tobytes(), is_rx=bool(i % 3), channel="can1" if i % 5 else None))
    text = path.read_text() + "(1702540800.123456) can1 7FF#00\n(5.5) can1 001#\n"
    assert candump._fast_log(text, "") is not None  # the fast paths did take this file
    assert fastlog.parse_clean_log(text.encode()) is not None
    slow = read_candump_lines(text.splitlines())
    assert len(slow) == 502
    for fast in (read_candump_text(text), fastlog.parse_clean_log(text.encode())):
        assert fast is not None and len(fast) == 502 and fast.format == "candump-log"
        for name in ("t", "arbitration_id", "flags", "direction", "dlc", "length", "channel"):
            assert np.array_equal(getattr(fast, name), getattr(slow, name)), name
        assert np.array_equal(fast.data, slow.data[:, :8]) and fast.channels == slow.channels


@pytest.mark.parametrize("name", ["candump_L.log", "candump_l_two_interfaces.log",
                                  "python_can.log", "corrupt.log", "truncated_tail.log"])
def test_the_numpy_parser_declines_files_that_are_not_clean(name: str) -> None:
    assert fastlog.parse_clean_log((DATA / name).read_bytes()) is None


def test_fast_message_factory_equals_message() -> None:
    tr = read_trace(DATA / "candump_L.log")
    make, payload = tr.message_factory()
    for i in range(len(tr)):
        a, b = make(i), tr.message(i)
        assert payload(i) == tr.payload(i)
        assert a.equals(b, timestamp_delta=0.0, check_channel=True, check_direction=True)


def test_an_asc_line_python_can_passes_over_is_reported_with_its_number() -> None:
    path = DATA / "asc_bad_line.asc"
    assert len(list(can.LogReader(str(path)))) == 11  # python-can: one frame fewer, no word
    tr = read_trace(path)
    assert len(tr) == 11 and tr.format == "asc"
    (issue,) = tr.issues  # the comment, statistics and chip status lines are ASC, not issues
    assert (issue.line, issue.reason) == (11, "unrecognised")
    assert issue.text == " 0.000470 1  1C5                  d 8 F6 00 88 13 80 96 98 00"
    assert path.read_text().splitlines()[issue.line - 1] == issue.text
    assert 0x1C5 not in tr.arbitration_id.tolist()
    reference = read_trace(DATA / "python_can.asc")
    kept = [i for i in range(len(reference)) if i != 4]  # every other frame is there
    assert [reference.payload(i) for i in kept] == [tr.payload(i) for i in range(len(tr))]
    assert tr.t.tolist() == [reference.t[i] for i in kept]


def test_asc_lines_python_can_fails_on_are_reported_and_the_rest_is_read(
        tmp_path: Path) -> None:
    lines = (DATA / "python_can.asc").read_text().splitlines(keepends=True)
    assert lines[5].startswith(" 0.000000 1  C2 ") and lines[7].startswith(" 0.000230 1  104 ")
    lines[5] = lines[5].replace("42 00 F4", "42 0Z F4")  # python-can raises: bad hex
    lines[7] = lines[7][:lines[7].index("2D") + 2] + "\n"  # 3 of 8 bytes: python-can keeps 3
    lines.insert(8, " 0.000300 1  104             Rx\n")  # python-can raises: no DLC
    path = tmp_path / "damaged.asc.gz"
    path.write_bytes(gzip.compress("".join(lines).encode()))
    tr = read_trace(path)
    assert [(x.line, x.reason) for x in tr.issues] == [
        (6, "bad_hex"), (8, "truncated"), (9, "truncated")]
    assert tr.issues[0].text == lines[5].rstrip("\n")
    # reading went on after each bad line, with the file's number base and time origin
    assert [int(x) for x in tr.arbitration_id[:3]] == [0x0C3, 0x144, 0x1C5]
    assert len(tr) == 10  # 12 less the two damaged
    _check_steps([tr.payload(2)])
    assert tr.t[2] == pytest.approx(0.000470, abs=1e-9)


def test_asc_in_decimal_base_resumes_in_decimal(tmp_path: Path) -> None:
    path = tmp_path / "dec.asc"
    path.write_text("date Thu Dec 14 08:00:00.0 2023\nbase dec  timestamps absolute\n"
                    "internal events logged\n 0.0 1  194 Rx d 2 10 20\n 0.1 1  XX Rx d 1 01\n"
                    " 0.2 1  194 Rx d 2 10 20\n 0.3 1  some event python-can does not know\n")
    tr = read_trace(path)
    assert [(x.line, x.reason) for x in tr.issues] == [(5, "bad_hex"), (7, "unrecognised")]
    assert tr.arbitration_id.tolist() == [194, 194] and tr.payload(1) == bytes([10, 20])
