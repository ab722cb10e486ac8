"""The design and seeds: a pure function of the spec; LHS strata; truncated distributions."""

from __future__ import annotations

import numpy as np
import pytest

from hil_bench.campaign.design import _unit, draw, run_seed, unit_design, value_of
from hil_bench.campaign.spec import InputSpec, load_spec


def test_design_is_a_function_of_the_spec(tiny):
    a = unit_design(tiny).copy()
    b = _unit("lhs", len(tiny.inputs), tiny.campaign.draws, tiny.campaign.seed)
    assert np.array_equal(a, b)
    assert draw(tiny, 3) == draw(load_spec(tiny.path), 3)


def test_lhs_one_point_per_stratum(tiny):
    u = unit_design(tiny)
    n = tiny.campaign.draws
    for j in range(u.shape[1]):
        assert sorted(np.floor(u[:, j] * n).astype(int)) == list(range(n))


def test_sobol_and_random():
    s = _unit("sobol", 3, 16, 1)
    assert s.shape == (16, 3) and np.all((s >= 0) & (s < 1))
    r = _unit("random", 3, 5, 1)
    assert r.shape == (5, 3) and not np.array_equal(r, _unit("random", 3, 5, 2))


def test_seeds_spawned_not_added(tiny):
    ss = np.random.SeedSequence(tiny.campaign.seed).spawn(6)
    for i in range(6):
        assert run_seed(tiny, i) == int(ss[i].generate_state(1, np.uint32)[0])
    assert len({run_seed(tiny, i) for i in range(6)}) == 6


@pytest.mark.parametrize("inp", [
    InputSpec(key="a.b", dist="normal", mean=1.0, std=2.0, low=0.0, high=1.5),
    InputSpec(key="a.b", dist="lognormal", median=1.0, sigma=1.0, low=0.5, high=4.0),
    InputSpec(key="a.b", low=-1.0, high=2.0),
])
def test_bounded_distributions(inp):
    v = np.array([value_of(inp, u) for u in np.linspace(0, 1, 101, endpoint=False)])
    assert np.all(np.diff(v) >= 0)            # inverse CDF: monotone in u
    assert v.min() >= inp.low and v.max() <= inp.high
    assert v[0] == pytest.approx(inp.low, abs=1e-9)


def test_categorical():
    inp = InputSpec(key="law.basis.kind", dist="categorical", values=("none", "a", "b"))
    assert [value_of(inp, u) for u in (0.0, 0.34, 0.67, 0.9999)] == ["none", "a", "b", "b"]
