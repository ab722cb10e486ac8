"""The controller and the emulator over real SocketCAN: lock-step processes bit-identical
to the in-process virtual bus, kernel filters per side, and the runtime's fault policy
under a broken link, a full transmit queue and delayed sensor frames."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import can
import pytest

import can_protocol as cp
from hil_bench.cli import main as bench_cli
from hil_bench.vmcan.compare import first_difference, frame_words

pytestmark = pytest.mark.vm

BUS = cp.BusConfig()
TORQUE_IDS = {cp.frame_id(BUS, cp.Function.TORQUE_CMD, n) for n in BUS.motors}
STEP_DONE_IDS = {cp.frame_id(BUS, cp.Function.STEP_DONE, BUS.controller)}


def _words(path: Path, ids: set[int]) -> list[str]:
    return frame_words(can.LogReader(path), ids)


def _torque_nm(word: str) -> float:
    ident, data = word.split("#")
    _, node = cp.split_frame_id(BUS, int(ident, 16))
    return float(cp.decode_torque_cmd(node, bytes.fromhex(data)).torque_nm)


@pytest.fixture
def lockstep(vm_case, vm_batch) -> dict:
    data = vm_case("lockstep_processes")
    ref = vm_batch["reference"]
    assert ref["rc"] == 0, ref["output"][-3000:]
    return {"vcan": Path(data["log"]), "virtual": ref["trace"], "data": data}


def test_lockstep_processes_ran_to_the_end(lockstep) -> None:
    data = lockstep["data"]
    assert data["emulator_rc"] == 0, data["emulator_output"]
    assert data["controller_rc"] == 0, data["controller_output"]
    assert f"plant time {float(data['duration']):.3f} s, controller RUNNING" in \
        data["emulator_output"], data["emulator_output"]


def _steps_and_tail(path: Path) -> tuple[list[str], list[str]]:
    """Torque and step-done frames up to the last step-done, and the torque frames after
    it (the controller's shutdown frames when its process stops)."""
    words = _words(path, TORQUE_IDS | STEP_DONE_IDS)
    last = max(i for i, w in enumerate(words) if int(w.split("#")[0], 16) in STEP_DONE_IDS)
    return words[:last + 1], words[last + 1:]


def test_torque_frames_over_vcan_processes_equal_the_virtual_bus_bit_for_bit(lockstep) -> None:
    vcan, _ = _steps_and_tail(lockstep["vcan"])
    virtual, _ = _steps_and_tail(lockstep["virtual"])
    torques = [w for w in vcan if int(w.split("#")[0], 16) in TORQUE_IDS]
    assert len(torques) >= 2 * 200  # two joints, 201 steps
    assert any(_torque_nm(w) != 0.0 for w in torques), "the controller never commanded torque"
    assert first_difference(vcan, virtual) is None, first_difference(vcan, virtual)


def test_controller_process_sends_zero_torque_when_it_stops(lockstep) -> None:
    _, tail = _steps_and_tail(lockstep["vcan"])
    assert len(tail) == len(TORQUE_IDS)
    assert [_torque_nm(w) for w in tail] == [0.0] * len(TORQUE_IDS)


def test_lockstep_session_log_decodes_with_cantools(lockstep) -> None:
    with open(lockstep["vcan"]) as log:
        done = subprocess.run(
            [sys.executable, "-m", "cantools", "decode", "--single-line", str(cp.DBC_PATH)],
            stdin=log, capture_output=True, text=True, check=False, timeout=300,
        )
    assert done.returncode == 0, done.stderr
    lines = [ln for ln in done.stdout.splitlines() if ln.strip()]
    assert len(lines) == sum(1 for _ in can.LogReader(lockstep["vcan"]))
    names = {m.name for m in cp.load_database().messages}
    undecoded = [ln for ln in lines if not any(f" {n}(" in ln for n in names)]
    assert not undecoded, undecoded[:5]


def test_lockstep_session_log_replays_bit_exact_into_a_fresh_controller(
        lockstep, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """The ``candump -L`` log of the two processes on vcan, replayed by ``hil-bench replay``
    into a fresh controller built from the same scenario, gives the same torque frames.

    The log is cut after the last step-done frame: what follows is the controller process's
    shutdown (zero torque as it stops, pinned by the test above), which no tick produces."""
    lines = Path(lockstep["vcan"]).read_text().splitlines(keepends=True)
    step_done = {f"{i:03X}#" for i in STEP_DONE_IDS}
    last = max(k for k, line in enumerate(lines) if any(t in line for t in step_done))
    cut = tmp_path / "session_until_last_step.log"
    cut.write_text("".join(lines[:last + 1]))
    scenario = lockstep["data"]["scenario"]
    status = bench_cli.main(["replay", str(cut), "--config", scenario])
    out = capsys.readouterr().out
    assert status == 0, out
    assert "BIT-EXACT" in out, out


def test_the_comparison_fails_on_one_flipped_bit(lockstep) -> None:
    vcan = _words(lockstep["vcan"], TORQUE_IDS)
    k = len(vcan) // 2
    ident, data = vcan[k].split("#")
    flipped = f"{int(data[:2], 16) ^ 0x01:02X}"
    tampered = [*vcan[:k], f"{ident}#{flipped}{data[2:]}", *vcan[k + 1:]]
    assert first_difference(tampered, vcan) == f"frame {k}: {tampered[k]} != {vcan[k]}"
    assert first_difference(vcan[:-1], vcan).startswith("lengths differ")
    with pytest.raises(AssertionError):
        assert first_difference(tampered, vcan) is None


def test_kernel_filters_give_each_side_only_its_frames(vm_case) -> None:
    data = vm_case("runtime_filtered_pair")
    assert data["first_torque_step"] is not None and data["state"] == "running"
    functions = {side: {cp.split_frame_id(BUS, int(i, 16))[0] for i in ids}
                 for side, ids in data["rx_ids"].items()}
    F = cp.Function
    assert functions["controller"] <= {F.ENCODER, F.IMU_GYRO, F.IMU_ACCEL, F.IMU_MAG, F.STEP,
                                       F.MOTOR_STATUS, F.ARM_CMD, F.ESTOP}
    assert functions["emulator"] <= {F.TORQUE_CMD, F.STEP_DONE, F.CONTROLLER_STATUS,
                                     F.ARM_CMD, F.ESTOP}
    assert {F.ENCODER, F.IMU_GYRO, F.STEP} <= functions["controller"]
    assert {F.TORQUE_CMD, F.STEP_DONE} <= functions["emulator"]
    torque_rx = sum(v for i, v in data["rx_ids"]["emulator"].items() if int(i, 16) in TORQUE_IDS)
    assert torque_rx == data["torque_frames_sent"]  # every torque frame, none twice


def _assert_fault_policy(data: dict, reason_prefix: str) -> None:
    assert data["first_torque_step"] is not None
    assert data["fault_reason"] is not None and data["fault_reason"].startswith(reason_prefix)
    assert data["states_after"] == ["fault"]
    assert data["torques_after"] == [0.0]  # zero torque from the fault on, latched
    assert data["served_after"]  # the process lives and answers every step
    assert data["rearmed_step"] is not None and data["rearmed_state"] == "running"


def test_interface_down_faults_with_zero_torque_and_rearms(vm_case) -> None:
    _assert_fault_policy(vm_case("runtime_link_down"), "bus_error")


def test_full_transmit_queue_faults_as_enobufs_and_rearms(vm_case) -> None:
    data = vm_case("runtime_enobufs")
    assert data["flood_frames_queued"][0] > 0
    _assert_fault_policy(data, "bus_error:enobufs")


def test_delayed_imu_frames_trip_the_stale_sensor_fault_and_rearm(vm_case) -> None:
    data = vm_case("runtime_netem_stale")
    assert all(line.startswith("0 ") for line in data["tc"]), data["tc"]
    _assert_fault_policy(data, "sensor_stale:imu")


# -- real time: one wall-clock time base in each process's recording -----------------------


#: why the real-time pair in the software-emulated guest is not held to a verdict
REALTIME_UNDER_TCG = (
    "real-time pair under TCG (software-emulated guest, 50 Hz): the guest's speed decides "
    "whether the controller arms before the emulator's start-up deadline (the operator "
    "repeats a missed arm) and whether the loop keeps time; the recording's order does not "
    "depend on it (drained watermark)")


@pytest.fixture
def realtime(vm_case) -> dict:
    data = vm_case("realtime_processes")
    assert data["emulator_rc"] == 0, data["emulator_output"]
    assert data["controller_rc"] == 0, data["controller_output"]
    return data


def _realtime_timings(realtime: dict) -> tuple:
    from hil_bench.trace.readers import read_trace
    from hil_bench.trace.timing import command_timing

    ctl = command_timing(read_trace(realtime["controller_log"]), BUS)
    emu = command_timing(read_trace(realtime["emulator_log"]), BUS)
    print(f"\nSocketCAN real time, controller trace: {ctl.as_dict()}\n"
          f"emulator trace: {emu.as_dict()}")
    return ctl, emu


_ORDER_BROKEN = re.compile(r"recording: (\d+) own frames written past the bound .*?, "
                           r"(\d+) written out of order")


def _order_broken(output: str) -> int:
    """Frames the recording itself reports out of order (its ``summary()`` at the end of
    the process's log): past its bound (``max_hold_s``, a loop more than 10 s behind) a
    waiting frame is written anyway, and a received one older than it then follows."""
    found = _ORDER_BROKEN.findall(output)
    if not found:
        return 0
    forced, late = found[-1]        # the last summary: the whole recording's
    return int(forced) + int(late)


def test_realtime_recordings_are_in_one_wall_clock_base(realtime) -> None:
    """Each process's recording: both directions, stamps that never go back, all on the
    guest's wall clock. The order does not depend on the guest's speed (the recording
    writes its own frames by the drained watermark), so this is no xfail; only a loop
    more than the recording's bound behind (a guest under heavy load) breaks it, and the
    recording then says so in its log: every step back must be one it reported."""
    ctl, emu = _realtime_timings(realtime)
    for name, t in (("controller", ctl), ("emulator", emu)):
        assert t.sent > 20 and t.received > 20, (name, t.as_dict())      # both directions
        reported = _order_broken(realtime[f"{name}_output"])
        assert t.backwards <= reported, (name, reported, t.as_dict())   # monotone
        # the guest's wall clock, read around the run
        assert realtime["wall_start"] <= t.first <= t.last <= realtime["wall_end"], name
    # a torque command is not stamped before the sensor frame it follows (a log's stamps
    # have microseconds: a command sent within the same microsecond shows a delay of 0)
    assert ctl.delays_s.size > 20
    assert ctl.delays_s.min() >= 0.0


@pytest.mark.xfail(reason=REALTIME_UNDER_TCG, strict=False)
def test_realtime_controller_answers_new_sensor_frames_within_five_periods(realtime) -> None:
    """The controller's reactions (each torque command with a sensor frame received since
    the command before it, from that frame): within 5 periods of the 50 Hz loop (the
    phases of the two loops are independent). Commands sent while no sensor frame comes
    (before the emulator streams, after it stops) are no reactions."""
    ctl, _ = _realtime_timings(realtime)
    assert ctl.reactions_s.size > 20, ctl.as_dict()
    assert ctl.reactions_s.min() >= 0.0
    assert ctl.reactions_s.max() < 5 * 0.02, ctl.as_dict()


@pytest.mark.xfail(reason=REALTIME_UNDER_TCG, strict=False)
def test_realtime_controller_stamps_its_commands_as_the_kernel_does(realtime) -> None:
    """The controller's own stamp of a torque frame against candump's (the kernel's echo
    of the same frame): the same base, apart by about the duration of ``send``."""
    from hil_bench.trace.readers import read_trace

    def stamps(path: str) -> dict[tuple[str, int], float]:
        """(frame word, occurrence) -> stamp: a payload repeats once the alive counter
        wraps, so the k-th occurrence of a word pairs with the k-th."""
        tr = read_trace(path)
        out: dict[tuple[str, int], float] = {}
        seen: dict[str, int] = {}
        for i in range(len(tr.t)):
            if int(tr.arbitration_id[i]) in TORQUE_IDS:
                msg = tr.message(i)
                word = f"{msg.arbitration_id:03X}#{bytes(msg.data).hex()}"
                seen[word] = seen.get(word, -1) + 1
                out[(word, seen[word])] = float(tr.t[i])
        return out

    own, kernel = stamps(realtime["controller_log"]), stamps(realtime["candump_log"])
    common = sorted(set(own) & set(kernel))
    assert len(common) > 20
    offsets = sorted(own[w] - kernel[w] for w in common)
    median = offsets[len(offsets) // 2]
    print(f"\ncontroller stamp - candump stamp of {len(common)} torque frames: median "
          f"{median * 1e6:.0f} us, range {offsets[0] * 1e6:.0f} .. {offsets[-1] * 1e6:.0f} us")
    assert abs(median) < 0.005
