"""The design: unit points from ``scipy.stats.qmc`` mapped to input values.

The whole design of a spec (``draws`` x inputs) is one deterministic function of the spec:
its generator is seeded with ``SeedSequence(seed)``, so a worker regenerates it from the
spec alone and draw ``i`` is row ``i`` of it. A uniform input is ``low + u (high - low)``;
a normal/log-normal one is the inverse CDF of its distribution truncated to [low, high] at
``u`` (``F^-1(F(low) + u (F(high) - F(low)))``); a categorical one takes value
``floor(u k)`` of its k values.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any

import numpy as np
from scipy import stats
from scipy.stats import qmc

from hil_bench.campaign.spec import CampaignSpec, InputSpec

__all__ = ["unit_design", "draw", "value_of", "run_seed"]


def _unit(design: str, d: int, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    if d == 0:
        return np.zeros((n, 0))
    if design == "lhs":
        return qmc.LatinHypercube(d, rng=rng).random(n)
    if design == "sobol":
        return qmc.Sobol(d, scramble=True, rng=rng).random_base2(int(round(math.log2(n))))
    return rng.random((n, d))


@lru_cache(maxsize=8)
def _cached(design: str, d: int, n: int, seed: int) -> np.ndarray:
    a = _unit(design, d, n, seed)
    a.setflags(write=False)
    return a


def unit_design(spec: CampaignSpec) -> np.ndarray:
    """(draws, inputs) points in [0, 1) of the spec's design (cached per process)."""
    c = spec.campaign
    return _cached(c.design, len(spec.inputs), c.draws, c.seed)


def value_of(inp: InputSpec, u: float) -> Any:
    """The value of ``inp`` at the unit coordinate ``u`` (module docstring)."""
    if inp.categorical:
        return inp.values[min(int(u * len(inp.values)), len(inp.values) - 1)]
    lo, hi = float(inp.low), float(inp.high)
    if inp.dist == "uniform":
        return lo + u * (hi - lo)
    if inp.dist == "normal":
        dist = stats.norm(loc=inp.mean, scale=inp.std)
    else:
        dist = stats.lognorm(s=inp.sigma, scale=inp.median)
    a, b = dist.cdf(lo), dist.cdf(hi)
    return float(np.clip(dist.ppf(a + u * (b - a)), lo, hi))


def draw(spec: CampaignSpec, i: int) -> dict[str, Any]:
    """Input values of draw ``i``, by key."""
    row = unit_design(spec)[i]
    return {inp.key: value_of(inp, float(u)) for inp, u in zip(spec.inputs, row, strict=True)}


def run_seed(spec: CampaignSpec, i: int) -> int:
    """The sensor-noise and fault seed of draw ``i``: ``SeedSequence(seed, spawn_key=(i,))``
    (equal to the i-th child of ``SeedSequence(seed).spawn``); the law variants of one
    draw share it, so they are paired on the same noise too."""
    ss = np.random.SeedSequence(spec.campaign.seed, spawn_key=(i,))
    return int(ss.generate_state(1, np.uint32)[0])
