"""Real SocketCAN behaviour the controller and the bench rely on, measured in one batch.

Each test asserts on what a case of ``guest_cases.py`` measured on a kernel with vcan.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import can
import cantools
import pytest

pytestmark = pytest.mark.vm

DBC = Path(__file__).resolve().parents[2] / "can_protocol" / "sphere.dbc"


def test_kernel_has_vcan0_and_vcan1_up(vm_case) -> None:
    data = vm_case("kernel")
    up = {line.split()[0] for line in data["links"] if line.strip() and "UP" in line}
    assert {"vcan0", "vcan1"} <= up


def test_kernel_receive_filters_pass_only_matching_ids(vm_case) -> None:
    data = vm_case("filters")
    n = data["per_id"]
    assert data["kernel_filtered"] == [True, True]  # set with CAN_RAW_FILTER, not in Python
    assert data["range_0x100_mask_0x7F0"] == {"0x100": n, "0x105": n, "0x10f": n}
    assert data["exact_0x200"] == {"0x200": n}
    # A bare CAN_RAW socket with the same kind of filter: nothing above the kernel filters.
    assert data["raw_socket_exact_0x300"] == {"0x300": n}


def test_send_periodic_uses_the_broadcast_manager(vm_case) -> None:
    data = vm_case("bcm_periodic")
    assert data["task_class"] == "can.interfaces.socketcan.socketcan.CyclicSendTask"
    # 10 ms period: the kernel's hrtimer keeps the rate.  Only loose bounds: under TCG on
    # a loaded host the guest's timers fire late now and then (never early).
    assert 20 <= data["count_1s"] <= 102
    assert 0.009 <= data["interval_p50_s"] <= 0.02
    assert data["data_before"] == [1]
    seq = data["data_after_modify"]
    assert 2 in seq and set(seq[seq.index(2):]) == {2}  # once updated, only the new data


def test_broadcast_manager_outlives_an_idle_process_and_dies_with_its_socket(vm_case) -> None:
    data = vm_case("bcm_periodic")
    # The kernel sends while the process does nothing: a BCM frame proves only that the
    # socket is open, so the controller's heartbeat must come from its loop.
    assert data["frames_while_process_idle_0p3s_drained"] > 0
    assert data["frames_after_stop"] == 0
    assert data["frames_after_socket_close"] == 0


def test_rate_limiting_qdisc_makes_sends_fail_and_is_survived(vm_case) -> None:
    data = vm_case("enobufs")
    assert data["qdisc_add_rc"] == 0, data["qdisc_add_err"]
    assert data["sent"] > 0
    failed = sum(data["errors"].values())
    assert failed > 0 and failed + data["sent"] == data["attempts"]
    # python-can waits for writability and reports a full queue; the bare non-blocking
    # syscall shows the kernel's errno underneath.
    assert data["messages"] == ["Transmit buffer full"]
    assert set(data["raw_nonblocking_errors"]) <= {"ENOBUFS", "EAGAIN"}
    assert sum(data["raw_nonblocking_errors"].values()) > 0
    assert data["send_ok_after_qdisc_removed"]


def test_netem_delays_frames_between_local_sockets(vm_case) -> None:
    data = vm_case("netem_delay")
    assert data["qdisc_add_rc"] == 0, data["qdisc_add_err"]
    if vm_case("kernel")["vcan_echo"] != "Y":
        pytest.fail("vcan must be loaded with echo=1 for a qdisc to act on local receivers")
    assert data["received"] == [20, 20]
    assert data["base_p50_s"] < 0.015
    assert data["delayed_min_s"] >= 0.019


def test_interface_down_fails_send_and_recv_then_recovers(vm_case) -> None:
    data = vm_case("link_down")
    assert (data["ip_down_rc"], data["ip_up_rc"]) == (0, 0)
    assert data["received_before"]
    assert data["send_error_while_down"] == "ENETDOWN"
    assert "Network is down" in data["recv_error_while_down"]
    assert data["send_error_after_up"] is None
    assert data["received_after_up"] == [2]


def test_candump_log_holds_every_frame_in_order(vm_case) -> None:
    data = vm_case("candump_log")
    assert data["candump_rc"] == 0
    assert data["candump_bound"], "candump never showed up in the receive list"
    frames = list(can.LogReader(Path(data["log"])))
    assert [[m.arbitration_id, m.data.hex()] for m in frames] == data["sent"]


def test_candump_log_decodes_with_cantools_and_the_project_dbc(vm_case) -> None:
    data = vm_case("candump_log")
    with open(data["log"]) as log:
        done = subprocess.run(
            [sys.executable, "-m", "cantools", "decode", "--single-line", str(DBC)],
            stdin=log, capture_output=True, text=True, check=False, timeout=120,
        )
    assert done.returncode == 0, done.stderr
    lines = [ln for ln in done.stdout.splitlines() if ln.strip()]
    assert len(lines) == len(data["sent"])
    names = {m.frame_id: m.name for m in cantools.database.load_file(DBC).messages}
    for line, (frame_id, _) in zip(lines, data["sent"], strict=True):
        assert f"{names[frame_id]}(" in line, line
