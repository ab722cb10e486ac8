"""State machine and fault monitor of the controller (pure, virtual time)."""

from __future__ import annotations

import pytest

from firmware_py.runtime.supervisor import Supervisor

T = 0.002


def _fresh(sup: Supervisor, now: float) -> None:
    for s in sup.streams:
        sup.accepted(s, now)


def _ready() -> Supervisor:
    sup = Supervisor(("imu", "enc"), T, stale_periods=3, e2e_reject_limit=2,
                     e2e_window_periods=50, overrun_limit=3)
    sup.update(0.0)
    assert sup.state == "waiting_for_sensors"
    _fresh(sup, 0.0)
    sup.update(0.0)
    assert sup.state == "ready"
    return sup


def test_boot_waits_for_every_stream() -> None:
    sup = Supervisor(("imu", "enc"), T)
    sup.update(0.0)
    sup.accepted("imu", 0.0)
    sup.update(0.0)
    assert sup.state == "waiting_for_sensors"
    sup.accepted("enc", 0.0)
    sup.update(0.0)
    assert sup.state == "ready"


def test_arm_needs_fresh_sensors_and_an_explicit_command() -> None:
    sup = _ready()
    sup.update(10 * T)                       # nothing arrived for 10 periods
    assert sup.state == "waiting_for_sensors"
    assert not sup.arm(10 * T)
    _fresh(sup, 11 * T)
    sup.update(11 * T)
    assert sup.state == "ready"              # ready is disarmed: no arm without a command
    assert sup.arm(11 * T)
    assert sup.state == "armed"
    sup.start_running()
    assert sup.state == "running"


@pytest.mark.parametrize("periods,stale", [(3, False), (4, True)])
def test_stale_after_more_than_three_periods(periods: int, stale: bool) -> None:
    sup = _ready()
    sup.arm(0.0)
    sup.start_running()
    sup.accepted("imu", periods * T)         # only one stream keeps coming
    sup.update(periods * T)
    assert (sup.state == "fault") is stale
    if stale:
        assert sup.fault_reason == "sensor_stale:enc"


def test_e2e_rejections_above_limit_fault_and_name_the_reason() -> None:
    sup = _ready()
    sup.arm(0.0)
    sup.start_running()
    for k in range(1, 4):
        _fresh(sup, k * T)
        sup.rejected("crc", k * T)
        sup.update(k * T)
        assert (sup.state == "fault") is (k == 3)
    assert sup.fault_reason == "e2e:crc"


def test_old_rejections_leave_the_window() -> None:
    sup = _ready()
    sup.arm(0.0)
    sup.start_running()
    for k in range(1, 400):
        _fresh(sup, k * T)
        if k % 60 == 0:                      # one rejection per 60 periods, window is 50
            sup.rejected("counter", k * T)
        sup.update(k * T)
    assert sup.state == "running"


def test_repeated_overruns_fault() -> None:
    sup = _ready()
    sup.arm(0.0)
    sup.start_running()
    for k in range(1, 3):
        sup.overrun(True)
        _fresh(sup, k * T)
        sup.update(k * T)
    sup.overrun(False)                       # a good period resets the run
    sup.update(3 * T)
    assert sup.state == "running"
    for k in range(4, 7):
        sup.overrun(True)
        _fresh(sup, k * T)
        sup.update(k * T)
    assert sup.state == "fault" and sup.fault_reason == "overrun"


def test_fault_latches_until_explicit_rearm() -> None:
    sup = _ready()
    sup.arm(0.0)
    sup.start_running()
    sup.fault("singularity")
    sup.fault("law_nonfinite")               # the first reason is kept
    _fresh(sup, T)
    sup.update(T)
    assert sup.state == "fault" and sup.fault_reason == "singularity"
    assert sup.arm(T)
    assert sup.state == "armed" and sup.fault_reason is None


def test_estop_latches_until_released() -> None:
    sup = _ready()
    sup.arm(0.0)
    sup.start_running()
    sup.estop()
    assert sup.state == "estop"
    assert not sup.arm(0.0)
    sup.release()
    _fresh(sup, T)
    sup.update(T)
    assert sup.state == "ready"
    assert sup.arm(T)


def _pausing_supervisor() -> Supervisor:
    sup = Supervisor(("imu",), period_s=0.002, stale_periods=3)      # stale after 6 ms
    sup.accepted("imu", 0.010)
    return sup


def test_the_controllers_own_pause_is_not_held_against_a_stream() -> None:
    # ticks at 12 ms, then the controller stalls: next tick at 32 ms, 18 ms beyond its
    # period, and no frame came meanwhile (the sender stalled with it)
    sup = _pausing_supervisor()
    assert sup.stale_streams(0.012) == []
    assert sup.stale_streams(0.032) == ["imu"]            # 22 ms of wall clock
    sup.paused(0.018, 0.032)
    assert sup.stale_streams(0.032) == []                  # 4 ms of running time
    assert sup.stale_streams(0.034) == []                  # 6 ms: the limit itself
    # still dead after the pause: stale 3 periods of running time after the frame
    assert sup.stale_streams(0.036) == ["imu"]


def test_a_pause_before_the_last_frame_excuses_nothing() -> None:
    sup = Supervisor(("imu",), period_s=0.002, stale_periods=3)
    sup.paused(0.018, 0.008)
    sup.accepted("imu", 0.010)
    assert sup.stale_streams(0.016) == []
    assert sup.stale_streams(0.018) == ["imu"]


def test_a_pause_that_began_before_the_last_frame_excuses_only_its_part_after() -> None:
    sup = _pausing_supervisor()
    sup.paused(0.010, 0.014)            # 4 ms to 14 ms: 4 ms of it after the frame at 10
    assert sup.stale_streams(0.020) == []                  # 10 - 4 = 6 ms
    assert sup.stale_streams(0.022) == ["imu"]


def test_a_running_controller_faults_on_a_stream_dead_through_its_pause() -> None:
    sup = _pausing_supervisor()
    sup.state = "running"
    sup.paused(0.018, 0.032)
    assert sup.update(0.032) == [] and sup.state == "running"
    assert sup.update(0.036) == ["imu"]
    assert sup.state == "fault" and sup.fault_reason == "sensor_stale:imu"
