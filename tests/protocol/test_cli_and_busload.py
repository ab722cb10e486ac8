"""``can-protocol busload`` / ``ids`` in-process, and the bus-load arithmetic."""

from __future__ import annotations

import json

import pytest

import can_protocol as cp
from can_protocol.budget import classic_frame_bits, fd_frame_time_s, schedule
from can_protocol.cli import main


def _run(capsys, *argv):
    assert main(list(argv)) in (0, 1)
    return capsys.readouterr().out


def test_busload_at_500_hz_fits_half_the_bus(capsys):
    result = json.loads(_run(capsys, "busload", "--rate", "500"))
    assert result["schedule"] == "hil" and result["format"] == "classic"
    assert 0.3 < result["worst_case_load"] <= 0.5 and result["fits_budget"]
    assert result["nominal_load"] < result["worst_case_load"]


def test_busload_at_1_khz_needs_can_fd(capsys):
    classic = json.loads(_run(capsys, "busload", "--rate", "1000", "--frames"))
    assert classic["worst_case_load"] > 0.5 and not classic["fits_budget"]
    assert classic["bitrate_needed_for_budget"] > 1_000_000
    assert main(["busload", "--rate", "1000", "--check"]) == 1
    capsys.readouterr()
    fd = json.loads(_run(capsys, "busload", "--rate", "1000", "--fd"))
    assert fd["fits_budget"] and fd["worst_case_load"] < classic["worst_case_load"]


def test_worst_case_frame_lengths():
    # Davis et al. 2007: 8 data bytes -> 135 bits worst case, 111 without stuffing
    assert classic_frame_bits(8) == 135 and classic_frame_bits(8, stuffing=False) == 111
    assert classic_frame_bits(0) == 55
    with pytest.raises(ValueError):
        classic_frame_bits(9)
    # with equal rates FD framing is longer than classic, faster with a 5x data phase
    assert fd_frame_time_s(8, 1e6, 1e6) > classic_frame_bits(8) * 1e-6
    assert fd_frame_time_s(8, 1e6, 5e6) < 0.5 * classic_frame_bits(8) * 1e-6


def test_load_is_sum_of_schedule():
    result = cp.busload(500.0, "robot")
    dlc = {f["name"]: f for f in result["frames"]}
    assert "STEP" not in dlc and dlc["TORQUE_CMD"]["instances"] == 2
    expected = sum(count * rate * classic_frame_bits(next(
        f["dlc"] for f in result["frames"] if f["function"] == function)) for function, count,
        rate in schedule(500.0, "robot")) / 1e6
    assert result["worst_case_load"] == pytest.approx(expected, rel=1e-6)
    # affine in the rate: the reported maximum rate lands exactly on the budget
    at_max = cp.busload(result["max_rate_hz_within_budget"], "robot")
    assert at_max["worst_case_load"] == pytest.approx(0.5, abs=1e-3)


def test_ids_subcommand(capsys):
    lines = [json.loads(x) for x in _run(capsys, "ids").splitlines()]
    assert lines[0] == {"id": "0x001", "function": "ESTOP", "node": 1, "data_id": "0x01"}
    assert lines[-1]["priority_violations"] == 0
    lines = [json.loads(x) for x in _run(capsys, "ids", "--layout", "node_major").splitlines()]
    assert lines[-1]["priority_violations"] > 0


@pytest.mark.parametrize("command", ["ids", "dbc"])
def test_bad_node_id_is_a_clear_error(command, capsys):
    assert main([command, "--controller", "999"]) == 2
    err = capsys.readouterr().err
    assert f"can-protocol {command}: error: controller" in err and "999" in err


def test_doctests_of_the_package():
    import doctest

    from can_protocol import budget, codecs, e2e, ids, receiver, sender

    for module in (budget, codecs, e2e, ids, receiver, sender):
        failed, attempted = doctest.testmod(module)
        assert attempted > 0 and failed == 0, module.__name__
