"""Final torque limiter and loop statistics."""

from __future__ import annotations

import numpy as np
import pytest

from can_protocol.hardening import harden
from firmware_py.config.runtime import RuntimeConfig
from firmware_py.config.typed import ConfigError, build
from firmware_py.runtime.limits import TorqueLimiter
from firmware_py.runtime.stats import LoopStatsWindow


def test_slew_then_clamp() -> None:
    lim = TorqueLimiter(tau_max=2.0, slew=100.0)
    dt = 0.002                               # 0.2 N m per period
    out = [lim.apply(np.array([5.0, -5.0]), dt) for _ in range(15)]
    np.testing.assert_allclose(out[0], [0.2, -0.2])
    np.testing.assert_allclose(out[4], [1.0, -1.0])
    np.testing.assert_allclose(out[-1], [2.0, -2.0])   # clamp holds


def test_nonfinite_law_output_gives_zero() -> None:
    lim = TorqueLimiter(tau_max=2.0, slew=1e6)
    lim.apply(np.array([1.0, 1.0]), 0.002)
    np.testing.assert_array_equal(lim.apply(np.array([np.nan, 1.0]), 0.002), [0.0, 0.0])


def test_stats_percentiles() -> None:
    w = LoopStatsWindow(size=100)
    for i in range(200):
        w.add(jitter_s=(i % 100) * 1e-6, compute_s=50e-6)
    s = w.summary()
    assert s.ticks == 200
    assert s.jitter_max_us == pytest.approx(99.0)
    assert s.jitter_p50_us == pytest.approx(49.5)
    assert s.compute_p99_us == pytest.approx(50.0)


def test_runtime_table_errors_name_the_key() -> None:
    cfg = build(RuntimeConfig, {"rate_hz": 1000, "cpu_affinity": [0]}, "runtime")
    assert cfg.period_s == pytest.approx(1e-3)
    with pytest.raises(ConfigError, match="runtime.rate_hz"):
        build(RuntimeConfig, {"rate_hz": -1}, "runtime")
    with pytest.raises(ConfigError, match="runtime.timing"):
        build(RuntimeConfig, {"timing": "fast"}, "runtime")
    with pytest.raises(ConfigError, match="runtime.bogus"):
        build(RuntimeConfig, {"bogus": 1}, "runtime")


def test_hardening_degrades_with_a_warning(caplog: pytest.LogCaptureFixture) -> None:
    applied = harden(cpu_affinity=(4096,))   # no such CPU
    assert applied == []
    assert "affinity" in caplog.text
