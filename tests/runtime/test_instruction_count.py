"""The instruction-count comparison of two commits (benchmarks/instructions.py): it reads
callgrind's totals right, and its difference of two runs is the cost per period. (A run of
the script itself under valgrind takes 10 min even on 100 periods: it is a benchmark, run
by hand, not part of the suite.)"""

from __future__ import annotations

import pytest

# the head and tail of a callgrind output file (valgrind 3.19, --cache-sim=no, two event
# kinds so that the column order is exercised)
_CALLGRIND_OUT = """\
# callgrind format
version: 1
creator: callgrind-3.19.0
pid: 27547
cmd:  /usr/bin/python3 /tmp/block.py
part: 1

desc: I1 cache:
desc: Timerange: Basic block 0 - 21813
desc: Trigger: Program termination

positions: line
events: Ir Ge
summary: 130644015 17
ob=(1) /usr/bin/python3.11
fl=(1) ???
fn=(1) _PyEval_EvalFrameDefault
0 1200 3
cfn=(2) PyObject_Free
calls=1 0
0 54
totals: 130644015 17
"""


@pytest.fixture(scope="module")
def instructions(load_benchmark):
    return load_benchmark("instructions")


def test_totals_are_read_by_event_name(instructions) -> None:
    assert instructions.callgrind_totals(_CALLGRIND_OUT) == {"Ir": 130644015, "Ge": 17}
    # a file without 'totals:' falls back on 'summary:'; trailing zero counts may be left out
    no_totals = _CALLGRIND_OUT.replace("totals: 130644015 17\n", "").replace(
        "summary: 130644015 17", "summary: 99")
    assert instructions.callgrind_totals(no_totals) == {"Ir": 99, "Ge": 0}
    # a function's cost line ("0 1200 3") is not a total
    assert instructions.callgrind_totals(_CALLGRIND_OUT)["Ir"] != 1200


@pytest.mark.parametrize("broken", [
    _CALLGRIND_OUT.replace("events: Ir Ge\n", ""),
    _CALLGRIND_OUT.replace("summary: 130644015 17\n", "").replace("totals: 130644015 17\n", ""),
    _CALLGRIND_OUT.replace("totals: 130644015 17", "totals: 1 2 3"),
])
def test_a_file_without_usable_totals_is_an_error(instructions, broken) -> None:
    with pytest.raises(ValueError):
        instructions.callgrind_totals(broken)


def test_the_difference_of_two_runs_is_the_cost_per_period(instructions) -> None:
    # start-up S = 5e9 in both runs, 300 000 per period, N = 1000 and 2N = 2000 periods
    start, per = 5_000_000_000, 300_000
    assert instructions.per_unit(start + 1000 * per, 1000, start + 2000 * per, 2000) == per
    # the counts the workers report are what divides (a lock-step run's pre-roll adds steps
    # to both)
    assert instructions.per_unit(start + 1003 * per, 1003, start + 2003 * per, 2003) == per
    with pytest.raises(ValueError):
        instructions.per_unit(start + 2000 * per, 2000, start + 1000 * per, 1000)
    with pytest.raises(ValueError):
        instructions.per_unit(start + 2000 * per, 1000, start + 1000 * per, 2000)
