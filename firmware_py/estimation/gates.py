"""Innovation gates: the chi-square quantile a Mahalanobis distance is held against.

``chi2_quantile(p, dof)`` is the ``p`` quantile of the chi-square distribution with
``dof`` degrees of freedom, ``F^-1(p) = 2 P^-1(dof/2, p)`` with ``P^-1`` the inverse of
the regularised lower incomplete gamma function (``scipy.special.gammaincinv``). It is
the expression ``scipy.stats.chi2.ppf`` evaluates, to the last bit, without importing
``scipy.stats``: that import is 0.4 s of a controller's start on the host and tens of
seconds under software emulation (docs/tests.md), for one number per filter.
"""

from __future__ import annotations

from scipy.special import gammaincinv

__all__ = ["chi2_quantile"]


def chi2_quantile(p: float, dof: int) -> float:
    """The ``p`` quantile of chi-square with ``dof`` degrees of freedom (0 < p < 1)."""
    if not 0.0 < p < 1.0:
        raise ValueError(f"a gate probability must be in (0, 1), not {p!r}")
    return float(2.0 * gammaincinv(dof / 2.0, p))
