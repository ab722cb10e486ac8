"""``hardened``: the real-time settings of ``[runtime]`` for a block, inherited by the
threads started in it, and the calling thread put back as it was afterwards (the
in-process demo runs its plots after the block)."""

from __future__ import annotations

import logging
import os
import threading

import pytest

from can_protocol.hardening import hardened, locked_kib
from hil_bench.hil.run import run_hil
from hil_bench.hil.setup import scenario_with


def _fifo_permitted() -> bool:
    before = (os.sched_getscheduler(0), os.sched_getparam(0))
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
    except OSError:
        return False
    os.sched_setscheduler(0, *before)
    return True


def test_a_thread_started_in_the_block_inherits_the_policy_and_the_caller_is_restored(
        caplog: pytest.LogCaptureFixture, fifo_allowed: None) -> None:
    before = os.sched_getscheduler(0)
    seen: list[int] = []
    with caplog.at_level(logging.WARNING), hardened(sched_fifo_priority=5) as applied:
        th = threading.Thread(target=lambda: seen.append(os.sched_getscheduler(0)))
        th.start()
        th.join()
    assert os.sched_getscheduler(0) == before
    if _fifo_permitted():
        assert applied == ["fifo:5"]
        assert seen == [os.SCHED_FIFO]
    else:
        # not permitted here: said so, and nothing changed
        assert applied == [] and seen == [before]
        assert "SCHED_FIFO 5 not applied" in caplog.text


def test_nothing_asked_nothing_applied() -> None:
    before = (os.sched_getscheduler(0), os.sched_getaffinity(0))
    with hardened() as applied:
        assert applied == []
    assert (os.sched_getscheduler(0), os.sched_getaffinity(0)) == before


def test_the_in_process_realtime_run_applies_runtime_hardening_and_undoes_it(
        caplog: pytest.LogCaptureFixture, fifo_allowed: None) -> None:
    before = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
    scenario = scenario_with({"runtime": {"sched_fifo_priority": 7, "mlockall": False}})
    with caplog.at_level(logging.INFO, logger="hil_bench"):
        res = run_hil(scenario, duration_s=0.3, realtime=True)
    assert res.loop is not None and res.loop.ticks > 50
    assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority) == before
    if _fifo_permitted():
        assert "real-time demo: fifo:7 (controller and emulator threads)" in caplog.text


def test_the_controller_run_on_the_calling_thread_puts_it_back(
        caplog: pytest.LogCaptureFixture, fifo_allowed: None) -> None:
    """``run_controller`` in real time on the caller's own thread (as a test or an embedding
    program calls it): the policy and the memory locking end with the loop, so nothing the
    caller starts afterwards inherits SCHED_FIFO."""
    from firmware_py.runtime.bus import make_bus
    from firmware_py.runtime.process import run_controller

    before = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
    scenario = scenario_with({"runtime": {"timing": "realtime", "sched_fifo_priority": 7,
                                          "mlockall": True}})
    with caplog.at_level(logging.INFO, logger="firmware_py"), \
            make_bus("virtual", f"hardened-{id(caplog)}") as bus:
        core = run_controller(scenario.controller, bus, lockstep=False, duration_s=0.2)
    assert core.ticks > 20
    if _fifo_permitted():
        assert "fifo:7" in caplog.text, caplog.text
    assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority) == before
    assert locked_kib() == 0


def test_the_machines_cap_lowers_or_drops_the_priority(monkeypatch: pytest.MonkeyPatch,
                                                       caplog: pytest.LogCaptureFixture
                                                       ) -> None:
    """``$SPHERE_HIL_SCHED_FIFO_MAX``: 0 keeps the default scheduler and says so; a cap
    below the configured priority is applied instead; a bad value is refused."""
    from can_protocol.hardening import PRIORITY_CAP_ENV, harden, priority_cap

    monkeypatch.setenv(PRIORITY_CAP_ENV, "0")
    with caplog.at_level(logging.INFO, logger="can_protocol.hardening"):
        with hardened(sched_fifo_priority=50) as applied:
            assert os.sched_getscheduler(0) != os.SCHED_FIFO
    assert applied == [] and "capped to 0" in caplog.text
    monkeypatch.setenv(PRIORITY_CAP_ENV, "3")
    if _fifo_permitted():
        with hardened(sched_fifo_priority=50) as applied:
            assert os.sched_getparam(0).sched_priority == 3
        assert applied == ["fifo:3"]
    for bad in ("high", "100", "-1"):
        monkeypatch.setenv(PRIORITY_CAP_ENV, bad)
        with pytest.raises(ValueError, match=PRIORITY_CAP_ENV):
            priority_cap()
        caplog.clear()
        with caplog.at_level(logging.WARNING, logger="can_protocol.hardening"):
            assert harden(sched_fifo_priority=5) == []      # no priority, and said why
        assert f"{PRIORITY_CAP_ENV} must be" in caplog.text
        assert os.sched_getscheduler(0) != os.SCHED_FIFO
