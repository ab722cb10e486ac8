"""The innovation gates' chi-square quantile, and the estimator's import without
scipy.stats and the other parts of scipy it does not use (firmware_py/estimation/gates.py,
filterpy_base.py)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from scipy.stats import chi2

from firmware_py.estimation.gates import chi2_quantile


@pytest.mark.parametrize("dof", [1, 2, 3, 6])
def test_quantile_is_scipy_stats_to_the_bit(dof: int) -> None:
    for p in np.concatenate([np.linspace(0.51, 0.99, 49), [0.999, 0.9999, 0.99999]]):
        assert chi2_quantile(float(p), dof) == float(chi2.ppf(p, dof))


@pytest.mark.parametrize("p", [0.0, 1.0, -0.1, 1.5, float("nan")])
def test_quantile_refuses_a_probability_outside_the_open_interval(p: float) -> None:
    with pytest.raises(ValueError, match="gate probability"):
        chi2_quantile(p, 3)


_PROBE = """
import sys
import firmware_py.runtime.process, firmware_py.estimation.fix, hil_bench.hil.emulate
import firmware_py.control.ball_robot, firmware_py.control.registry
print("stats_loaded_before_use", "scipy.stats" in sys.modules)
print("unused_loaded_before_use", sorted(m for m in ("scipy.ndimage", "scipy.integrate",
                                                    "scipy.optimize") if m in sys.modules))
import filterpy.stats
from filterpy.kalman import ExtendedKalmanFilter
import numpy as np
kf = ExtendedKalmanFilter(2, 1)
kf.predict()
kf.update(np.array([0.5]), lambda x: np.array([[1.0, 0.0]]), lambda x: x[:1])
print("log_likelihood", kf.log_likelihood)
print("innovation", float(np.ravel(kf.y)[0]), float(np.ravel(kf.S)[0]))
print("stats_loaded_after_use", "scipy.stats" in sys.modules)
print("gaussian", filterpy.stats.gaussian(0.0, 0.0, 1.0))
from filterpy.discrete_bayes import normalize
print("normalized", *normalize(np.array([1.0, 3.0])))
print("ndimage_loaded_after_use", "scipy.ndimage" in sys.modules)
"""


def test_the_runtime_imports_without_scipy_stats_and_filterpy_still_works() -> None:
    out = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True,
                         check=True, timeout=120).stdout.split("\n")
    lines = dict(line.split(" ", 1) for line in out if line)
    assert lines["stats_loaded_before_use"] == "False"
    # the histogram filter's scipy.ndimage and the paper reference's scipy.integrate
    assert lines["unused_loaded_before_use"] == "[]"
    # the filter's likelihood is filterpy's (scipy.stats, loaded at first use): the
    # normal log density of its innovation y under its covariance S
    y, S = map(float, lines["innovation"].split())
    expected = -0.5 * (np.log(2.0 * np.pi * S) + y * y / S)
    assert float(lines["log_likelihood"]) == pytest.approx(expected, rel=1e-12)
    assert lines["stats_loaded_after_use"] == "True"
    assert float(lines["gaussian"]) == pytest.approx(1.0 / np.sqrt(2.0 * np.pi))
    assert lines["normalized"] == "0.25 0.75"
    assert lines["ndimage_loaded_after_use"] == "True"
