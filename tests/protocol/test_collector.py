"""The real-time collector policy: no automatic pass after the freeze, only young passes
while torque is applied, the older generations on CPython's schedule without torque, and
every pass timed."""

from __future__ import annotations

import gc
import weakref

import pytest

from can_protocol.collector import RealtimeCollector, collector_for


class Node:
    """A container that can sit in a reference cycle."""

    def __init__(self) -> None:
        self.other: Node | None = None


def make_cycles(n: int) -> weakref.ref:
    """``n`` two-node cycles, dropped at once; a weak reference to the last node."""
    ref = None
    for _ in range(n):
        a, b = Node(), Node()
        a.other, b.other = b, a
        ref = weakref.ref(a)
    return ref


@pytest.fixture
def collector():
    was = gc.isenabled()
    c = RealtimeCollector(young_limit=500)
    c.freeze()
    yield c
    c.release()
    gc.unfreeze()
    assert gc.isenabled() == was


def test_freeze_switches_automatic_passes_off_and_freezes_the_heap(collector) -> None:
    assert not gc.isenabled()
    assert collector.stats().frozen > 0 and gc.get_freeze_count() > 0
    ref = make_cycles(5000)          # far past threshold0: CPython would have collected
    assert ref() is not None, "an automatic pass ran after the freeze"
    assert collector.stats().passes == (0, 0, 0)


def test_only_young_passes_while_torque_is_applied(collector) -> None:
    for _ in range(40):
        make_cycles(600)
        assert collector.after_tick(torque_on=True) in (-1, 0)
    stats = collector.stats()
    assert stats.passes[0] > 0 and stats.passes[1] == stats.passes[2] == 0
    assert stats.running_passes == stats.passes
    # young cycles are collected by the young passes: nothing piles up
    ref = make_cycles(600)
    assert collector.after_tick(torque_on=True) == 0
    assert ref() is None


def test_no_pass_below_the_young_limit(collector) -> None:
    gc.collect(0)
    assert gc.get_count()[0] < collector.young_limit
    assert collector.after_tick(torque_on=False) == -1
    assert collector.after_tick(torque_on=True) == -1


def test_older_generations_follow_cpython_schedule_without_torque(collector) -> None:
    _, threshold1, threshold2 = gc.get_threshold()
    generations = []
    for _ in range((threshold1 + 1) * (threshold2 + 1) + 5):
        make_cycles(600)
        generations.append(collector.after_tick(torque_on=False))
    assert 1 in generations and 2 in generations
    assert collector.stats().running_passes == (0, 0, 0)
    assert collector.stats().passes[2] >= 1


def test_a_pass_from_elsewhere_while_running_is_counted_and_timed(collector) -> None:
    collector.after_tick(torque_on=True)      # the state the loop last reported
    gc.collect()                               # a library's full pass
    stats = collector.stats()
    assert stats.passes[2] == 1
    assert stats.running_passes == (0, 0, 1)
    assert stats.running_pause_max_us > 0.0
    assert stats.pause_max_us[2] == stats.running_pause_max_us


def test_release_restores_automatic_collection_and_removes_the_timer() -> None:
    was = gc.isenabled()
    c = RealtimeCollector()
    c.freeze()
    c.release()
    gc.unfreeze()
    assert gc.isenabled() == was
    assert c._on_pass not in gc.callbacks
    gc.collect()
    assert c.stats().passes == (0, 0, 0)


def test_policy_from_the_configuration() -> None:
    assert collector_for("python") is None
    assert isinstance(collector_for("frozen", 123), RealtimeCollector)
    assert collector_for("frozen", 123).young_limit == 123
    with pytest.raises(ValueError, match="collector"):
        collector_for("generational")
    with pytest.raises(ValueError, match="young_limit"):
        RealtimeCollector(young_limit=0)
