"""The frame-digest script that compares two commits' output (benchmarks/frame_digest.py)
sees what it must: the same run twice gives the same digests, and a changed frame, a
changed timestamp or a changed log record changes them."""

from __future__ import annotations

import can
import pytest


@pytest.fixture(scope="module")
def digest(load_benchmark):
    return load_benchmark("frame_digest")


def test_scripted_sequence_is_reproducible_and_walks_the_state_machine(digest) -> None:
    first = digest.scripted_case(periods=400)
    second = digest.scripted_case(periods=400)
    assert first == second
    # the script arms, faults (CRC, stale stream), E-stops, releases and re-arms: the log
    # records of those transitions are part of what is compared
    assert first["logs"] >= 20 and first["frames"] > 800
    assert first["final_state"] == "ready"


def test_digest_sees_payload_timestamp_and_log_changes(digest) -> None:
    frames = [can.Message(arbitration_id=0x43, data=b"\x01\x02\x03\x04", timestamp=0.002),
              can.Message(arbitration_id=0x44, data=b"\x05\x06\x07\x08", timestamp=0.002)]
    ref = digest.frames_digest(frames)
    changed = [can.Message(arbitration_id=0x43, data=b"\x01\x02\x03\x05", timestamp=0.002),
               frames[1]]
    later = [frames[0], can.Message(arbitration_id=0x44, data=b"\x05\x06\x07\x08",
                                    timestamp=0.002 + 1e-15)]
    assert digest.frames_digest(changed) != ref
    assert digest.frames_digest(later) != ref
    assert digest.frames_digest(frames[::-1]) != ref
    assert digest.lines_digest(["a", "b"]) != digest.lines_digest(["a", "c"])


@pytest.fixture(scope="module")
def compare(load_benchmark):
    return load_benchmark("compare_commits")


def test_verdict_fails_on_output_and_measures_a_reference_difference(compare, tmp_path) -> None:
    import numpy as np

    base_dir, head_dir = tmp_path / "base", tmp_path / "head"
    base_dir.mkdir()
    head_dir.mkdir()
    ref = np.linspace(0.0, 1.0, 10).reshape(5, 2)
    np.save(base_dir / "demo_ref.npy", ref)
    np.save(head_dir / "demo_ref.npy", ref + 2e-12)
    row = {"name": "demo", "frames": 3, "frames_sha256": "a", "logs": 1, "logs_sha256": "b",
           "result_sha256": "c", "reference_sha256": "r0"}
    moved_ref = {**row, "reference_sha256": "r1"}
    differ, ref_diff = compare.digest_verdict({"demo": row}, {"demo": moved_ref},
                                              base_dir, head_dir)
    assert differ == []                      # the runtime's output is the same
    assert ref_diff["demo"] == pytest.approx(2e-12, rel=1e-3)
    for key in ("frames_sha256", "logs_sha256", "result_sha256"):
        differ, _ = compare.digest_verdict({"demo": row}, {"demo": {**row, key: "x"}},
                                           base_dir, head_dir)
        assert differ == ["demo"], key
    differ, _ = compare.digest_verdict({"demo": row}, {}, base_dir, head_dir)
    assert differ == ["demo"]                # a case this checkout lacks is a difference
    differ, _ = compare.digest_verdict({}, {"demo": row}, base_dir, head_dir)
    assert differ == []                      # one only it has (a new scenario) is not
