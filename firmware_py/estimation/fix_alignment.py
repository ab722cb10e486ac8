"""The localizer frame's alignment to the controller's: ``z_L = o + Rz(phi) p`` fitted to
pairs of a dead-reckoned contact point ``p`` and the fix ``z_L`` of the same capture time
(the ``"estimate"`` alignment of :class:`firmware_py.estimation.fix.PositionFixFilter`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

__all__ = ["procrustes_2d", "fit_alignment"]


def procrustes_2d(p: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares ``(o, phi)`` of ``z_i = o + Rz(phi) p_i`` for (N, 2) point pairs."""
    pm, zm = p.mean(axis=0), z.mean(axis=0)
    pc, zc = p - pm, z - zm
    cross = float(np.sum(pc[:, 0] * zc[:, 1] - pc[:, 1] * zc[:, 0]))
    dot = float(np.sum(pc[:, 0] * zc[:, 0] + pc[:, 1] * zc[:, 1]))
    phi = math.atan2(cross, dot)
    c, s = math.cos(phi), math.sin(phi)
    return zm - np.array([c * pm[0] - s * pm[1], s * pm[0] + c * pm[1]]), phi


def fit_alignment(pairs: Iterable[tuple[np.ndarray, np.ndarray]], min_span_m: float
                  ) -> tuple[np.ndarray, float] | None:
    """``(o, phi)`` of :func:`procrustes_2d` over the ``(p, z_L)`` pairs, or None while the
    points ``p`` spread less than ``min_span_m`` (RMS distance from their mean [m]): over a
    shorter span the heading is not determined."""
    pairs = list(pairs)
    ps = np.array([a for a, _ in pairs])
    zs = np.array([b for _, b in pairs])
    spread = math.sqrt(float(np.mean(np.sum((ps - ps.mean(axis=0)) ** 2, axis=1))))
    if not spread >= min_span_m:     # a NaN spread fits nothing either
        return None
    return procrustes_2d(ps, zs)
