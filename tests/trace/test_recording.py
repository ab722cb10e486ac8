"""Recording: formats by suffix, rotation, thread safety, and no lost tail on signals."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import threading
from pathlib import Path

import can
import pytest

from can_protocol.recording import RecordingError, open_recorder, parse_size, size_argument
from hil_bench.trace.readers import read_trace, read_traces, rotated_parts

ROOT = Path(__file__).resolve().parents[2]


def _frames(n: int, start: float = 1_702_540_800.0) -> list[can.Message]:
    return [can.Message(timestamp=start + 0.002 * i, arbitration_id=0x0C2 + (i % 3),
                        is_extended_id=False, data=i.to_bytes(4, "little") + b"\x5a",
                        is_rx=bool(i % 2)) for i in range(n)]


@pytest.mark.parametrize("suffix", [".log", ".asc", ".blf", ".csv"])
def test_every_format_round_trips_through_python_can_and_our_reader(tmp_path: Path,
                                                                    suffix: str) -> None:
    path = tmp_path / f"run{suffix}"
    sent = _frames(50)
    with open_recorder(path) as rec:
        for msg in sent:
            rec.on_message_received(msg)
    assert rec.frames == 50
    ours = read_trace(path)
    theirs = list(can.LogReader(str(path)))
    assert len(ours) == len(theirs) == 50
    assert not ours.issues
    for i, msg in enumerate(sent):
        assert ours.payload(i) == bytes(msg.data) == bytes(theirs[i].data)
        assert int(ours.arbitration_id[i]) == msg.arbitration_id
    if suffix != ".csv":  # python-can's CSV has no direction column
        assert [int(d) for d in ours.direction] == [int(m.is_rx) for m in sent]
    if suffix in (".log", ".blf", ".csv"):  # ASC stores times relative to the first frame
        assert ours.t[-1] == pytest.approx(sent[-1].timestamp, abs=1e-5)


def test_blf_takes_a_channel_whose_number_does_not_fit_its_field(tmp_path: Path) -> None:
    """BLF keeps a channel as a 16-bit number read from the name's trailing digits: a
    generated virtual channel such as "hil-af612796" (612796) goes to the writer's default
    channel instead of failing the recording; the frame itself is not changed."""
    path = tmp_path / "run.blf"
    names = ["hil-af612796", "vcan3", "hil-65534", "hil-65535", None, 7]
    sent = [can.Message(timestamp=1.0 + i, arbitration_id=0x0C2, is_extended_id=False,
                        data=[i], channel=name, is_fd=bool(i % 2))
            for i, name in enumerate(names)]
    with open_recorder(path) as rec:
        for msg in sent:
            rec.on_message_received(msg)
    assert [m.channel for m in sent] == names
    back = list(can.BLFReader(str(path)))
    assert [bytes(m.data) for m in back] == [bytes([i]) for i in range(len(names))]
    # python-can's reader gives the stored number - 1; the default channel is stored as 1
    assert [m.channel for m in back] == [0, 3, 65534, 0, 0, 7]


def test_missing_suffix_means_candump_log_and_unknown_suffix_is_refused(tmp_path: Path) -> None:
    with open_recorder(tmp_path / "run") as rec:
        rec.on_message_received(_frames(1)[0])
    assert (tmp_path / "run.log").read_text().startswith("(1702540800.000000) vcan0 0C2#")
    with pytest.raises(RecordingError, match="unknown suffix '.mp3'"):
        open_recorder(tmp_path / "run.mp3")
    with pytest.raises(RecordingError, match="max_bytes"):
        open_recorder(tmp_path / "x.log", max_bytes=0)


def test_size_rotation_keeps_every_frame_in_order(tmp_path: Path) -> None:
    base = tmp_path / "rot.log"
    sent = _frames(400)
    with open_recorder(base, max_bytes=2000) as rec:
        for msg in sent:
            rec.on_message_received(msg)
    parts = rotated_parts(base)
    assert rec.rollover_count >= 5
    assert len(parts) == rec.rollover_count + 1 and parts[-1] == base
    assert all(p.stat().st_size < 2000 + 100 for p in parts)
    trace = read_traces(parts)
    assert len(trace) == 400
    assert [trace.payload(i)[:4] for i in range(400)] == [i.to_bytes(4, "little")
                                                         for i in range(400)]


@pytest.mark.parametrize("text, size", [
    ("50000000", 50_000_000), ("4096B", 4096), ("10K", 10 * 1024), ("10k", 10 * 1024),
    ("10KiB", 10 * 1024), ("10KB", 10_000), ("10M", 10 * 1024 ** 2), ("10 MB", 10 ** 7),
    ("1G", 1024 ** 3), ("1gb", 10 ** 9), ("2T", 2 * 1024 ** 4)])
def test_sizes_with_and_without_a_unit(text: str, size: int) -> None:
    assert parse_size(text) == size


@pytest.mark.parametrize("text", ["", "M", "1.5M", "-5", "10X", "10Mi", "10 M B", "0", "0K"])
def test_what_is_not_a_size(text: str) -> None:
    import argparse

    with pytest.raises(RecordingError):
        parse_size(text)
    with pytest.raises(argparse.ArgumentTypeError):
        size_argument(text)


def test_two_threads_writing_at_once_lose_nothing(tmp_path: Path) -> None:
    path = tmp_path / "threads.log"
    rec = open_recorder(path)

    def writer(offset: int) -> None:
        for i in range(2000):
            rec.on_message_received(can.Message(timestamp=1.0, arbitration_id=offset,
                                                is_extended_id=False, data=i.to_bytes(2, "big")))

    threads = [threading.Thread(target=writer, args=(k,)) for k in (0x10, 0x20)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    rec.stop()
    trace = read_trace(path)
    assert len(trace) == 4000 and not trace.issues
    for arb in (0x10, 0x20):
        rows = [trace.payload(i) for i in range(4000) if trace.arbitration_id[i] == arb]
        assert rows == [i.to_bytes(2, "big") for i in range(2000)]


def test_frames_after_stop_are_counted_not_written(tmp_path: Path) -> None:
    rec = open_recorder(tmp_path / "s.log")
    rec.on_message_received(_frames(1)[0])
    rec.stop()
    rec.on_message_received(_frames(1)[0])
    rec.stop()  # idempotent
    assert (rec.frames, rec.dropped, rec.closed) == (1, 1, True)


_CHILD = textwrap.dedent("""
    import sys, time, can
    from can_protocol.recording import open_recorder
    path, n, mode = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    rec = open_recorder(path)
    i = 0
    while mode == "forever" or i < n:
        rec.on_message_received(can.Message(timestamp=i * 0.002, arbitration_id=0x42,
                                            is_extended_id=False, data=i.to_bytes(4, "little")))
        i += 1
        if i == n:
            print("ready", flush=True)
    while True:
        time.sleep(1)
""")


def _run_and_kill(tmp_path: Path, suffix: str, sig: int, n: int, mode: str) -> Path:
    path = tmp_path / f"killed{suffix}"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    child = subprocess.Popen([sys.executable, "-c", _CHILD, str(path), str(n), mode],
                             stdout=subprocess.PIPE, env=env, text=True)
    try:
        assert child.stdout is not None
        assert child.stdout.readline().strip() == "ready"
        child.send_signal(sig)
        child.wait(timeout=20)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert child.returncode != 0  # it died of the signal (or of KeyboardInterrupt)
    return path


@pytest.mark.parametrize(("suffix", "sig"), [
    (".blf", signal.SIGTERM),   # BLF buffers a container: only the handler can save it
    (".blf", signal.SIGINT),    # KeyboardInterrupt, then the exit hook closes it
    (".log", signal.SIGKILL),   # cannot be handled: per-frame flush keeps every line
    (".asc", signal.SIGTERM),
], ids=["blf-sigterm", "blf-sigint", "log-sigkill", "asc-sigterm"])
def test_a_killed_recorder_keeps_every_frame_it_logged(tmp_path: Path, suffix: str,
                                                       sig: int) -> None:
    n = 3000
    path = _run_and_kill(tmp_path, suffix, sig, n, "exact")
    trace = read_trace(path)
    assert not trace.issues
    assert len(trace) == n
    assert trace.payload(n - 1) == (n - 1).to_bytes(4, "little")


def test_sigterm_while_writing_leaves_a_clean_contiguous_file(tmp_path: Path) -> None:
    path = _run_and_kill(tmp_path, ".log", signal.SIGTERM, 2000, "forever")
    trace = read_trace(path)
    assert not trace.issues  # no half-written last line
    assert len(trace) >= 2000
    assert [trace.payload(i) for i in range(len(trace))] == [
        i.to_bytes(4, "little") for i in range(len(trace))]


def test_closing_the_last_recorder_puts_the_process_handler_back(tmp_path: Path) -> None:
    calls: list[int] = []

    def handler(signum: int, frame: object) -> None:
        calls.append(signum)

    saved = signal.signal(signal.SIGTERM, handler)
    try:
        first = open_recorder(tmp_path / "a.log")
        second = open_recorder(tmp_path / "b.log")     # two open: the guard is not chained
        assert signal.getsignal(signal.SIGTERM) is not handler
        os.kill(os.getpid(), signal.SIGTERM)           # flushes both, then the handler runs
        assert calls == [signal.SIGTERM]
        first.stop()
        second.stop()
        assert signal.getsignal(signal.SIGTERM) is handler
        os.kill(os.getpid(), signal.SIGTERM)
        assert calls == [signal.SIGTERM] * 2
    finally:
        signal.signal(signal.SIGTERM, saved)
