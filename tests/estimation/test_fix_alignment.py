"""The localizer alignment fit (firmware_py.estimation.fix_alignment)."""

from __future__ import annotations

import math

import numpy as np

from firmware_py.estimation.fix_alignment import fit_alignment


def _pairs(points: np.ndarray, origin: tuple[float, float], phi: float
           ) -> list[tuple[np.ndarray, np.ndarray]]:
    c, s = math.cos(phi), math.sin(phi)
    rot = np.array([[c, -s], [s, c]])
    return [(p, np.asarray(origin) + rot @ p) for p in points]


def test_a_spread_set_of_pairs_gives_the_alignment_back() -> None:
    pts = np.random.default_rng(3).uniform(-1.0, 1.0, (8, 2))
    fit = fit_alignment(_pairs(pts, (0.4, -1.2), 0.7), min_span_m=0.1)
    assert fit is not None
    origin, phi = fit
    np.testing.assert_allclose(origin, [0.4, -1.2], atol=1e-12)
    assert abs(phi - 0.7) < 1e-12


def test_points_closer_than_the_span_fit_nothing() -> None:
    pts = np.random.default_rng(4).uniform(-0.01, 0.01, (8, 2))
    assert fit_alignment(_pairs(pts, (1.0, 2.0), 0.3), min_span_m=0.1) is None
    nan = [(np.array([math.nan, 0.0]), np.zeros(2))] * 3
    assert fit_alignment(nan, min_span_m=0.1) is None
