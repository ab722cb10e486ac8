"""``command_timing``: the time base of a recording, the delays and the reactions."""

from __future__ import annotations

import can
import numpy as np
import pytest

import can_protocol as cp
from hil_bench.trace.frames import Trace
from hil_bench.trace.timing import command_timing

BUS = cp.BusConfig()
SENSOR = cp.frame_id(BUS, cp.Function.IMU_GYRO, BUS.imu)
TORQUE = cp.frame_id(BUS, cp.Function.TORQUE_CMD, BUS.motors[0])


def _trace(rows: list[tuple[float, int, bool]]) -> Trace:
    """(stamp, id, received) rows as a recording (the data does not matter here)."""
    return Trace.from_messages(
        can.Message(timestamp=t, arbitration_id=fid, is_extended_id=False, is_rx=rx,
                    data=bytes(8)) for t, fid, rx in rows)


def test_reactions_are_the_commands_that_answer_new_sensor_frames() -> None:
    rows = [(0.000, TORQUE, False),                      # before any sensor frame: an orphan
            (0.010, SENSOR, True), (0.012, SENSOR, True),
            (0.015, TORQUE, False),                      # reacts to the frame at 0.012
            (0.025, TORQUE, False),                      # nothing new since: no reaction
            (0.030, SENSOR, True),
            (0.031, TORQUE, False),                      # reacts to 0.030
            (0.041, TORQUE, False), (0.051, TORQUE, False)]   # the sensors have stopped
    timing = command_timing(_trace(rows), BUS)
    assert timing.orphans == 1 and timing.backwards == 0
    assert timing.sent == 6 and timing.received == 3
    np.testing.assert_allclose(timing.delays_s, [0.003, 0.013, 0.001, 0.011, 0.021])
    np.testing.assert_allclose(timing.reactions_s, [0.003, 0.001])
    summary = timing.as_dict()
    assert summary["reactions"] == 2 and summary["commands"] == 5
    assert summary["reaction_max_us"] == pytest.approx(3000.0)
    assert summary["delay_max_us"] == pytest.approx(21000.0)


def test_a_stamp_that_goes_back_is_counted() -> None:
    timing = command_timing(_trace([(1.0, SENSOR, True), (0.9, TORQUE, False),
                                    (1.1, TORQUE, False)]), BUS)
    assert timing.backwards == 1
    assert timing.reactions_s.size == 1


def test_a_trace_without_sensor_frames_has_no_reactions() -> None:
    timing = command_timing(_trace([(0.0, TORQUE, False), (0.01, TORQUE, False)]), BUS)
    assert timing.orphans == 2 and timing.reactions_s.size == 0
    assert np.isnan(timing.percentile_us(50, reactions=True))
