"""The exporter's frames read a block at a time (hil_bench.foxglove.stream): the same
frames as the whole-file reader, in order, whatever the block boundaries; bad lines
reported; files the block parser does not take read whole."""

from __future__ import annotations

import gzip

import pytest

from hil_bench.foxglove import stream
from hil_bench.trace.readers import read_trace

_LINES = [f"({1.0 + k * 0.002:.6f}) vcan0 {0x42 + (k % 3):03X}#{k % 256:02X}{(k * 7) % 256:02X}"
          f"0102 {'R' if k % 2 else 'T'}\n" for k in range(500)]


def _fields(frames) -> list[tuple]:
    return [(f.timestamp, f.arbitration_id, bytes(f.data), f.dlc, f.is_rx, f.channel,
             f.is_extended_id) for f in frames]


@pytest.mark.parametrize("gz", [False, True], ids=["log", "log.gz"])
def test_blocks_give_the_whole_file_readers_frames(tmp_path, monkeypatch, gz) -> None:
    path = tmp_path / ("t.log.gz" if gz else "t.log")
    text = "".join(_LINES).encode()
    path.write_bytes(gzip.compress(text) if gz else text)
    monkeypatch.setattr(stream, "BLOCK", 777)        # cuts inside lines, many blocks
    issues: list = []
    got = _fields(stream.stream_frames([path], issues))
    want = read_trace(path)
    message, _ = want.message_factory()
    assert got == _fields(message(i) for i in range(len(want)))
    assert len(got) == 500 and not issues


def test_a_bad_line_in_a_later_block_is_reported_and_the_rest_read(tmp_path, monkeypatch
                                                                    ) -> None:
    path = tmp_path / "t.log"
    lines = list(_LINES)
    lines[300] = "this is not a frame\n"
    path.write_text("".join(lines))
    monkeypatch.setattr(stream, "BLOCK", 4096)
    issues: list = []
    got = list(stream.stream_frames([path], issues))
    assert len(got) == 499
    assert len(issues) == 1 and issues[0].line == 301 and issues[0].text.startswith("t.log: ")
    assert all(b.timestamp > a.timestamp for a, b in zip(got, got[1:], strict=False))


def test_relative_stamps_and_several_files_read_whole_in_order(tmp_path) -> None:
    rel = tmp_path / "rel.log"
    rel.write_text("(000.000000) can0 042#01\n(000.002000) can0 042#02\n")  # candump -t d
    plain = tmp_path / "b.log"
    plain.write_text("".join(_LINES[:10]))
    issues: list = []
    got = list(stream.stream_frames([rel, plain], issues))
    want = read_trace(rel)
    assert [f.timestamp for f in got[:2]] == want.t.tolist()
    assert [bytes(f.data) for f in got[:2]] == [b"\x01", b"\x02"] and len(got) == 12


def test_a_missing_file_raises_when_it_is_reached(tmp_path) -> None:
    frames = stream.stream_frames([tmp_path / "nope.log"], [])
    with pytest.raises(stream.TraceFormatError):
        next(frames)
