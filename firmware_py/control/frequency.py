"""Online estimate of a signal's dominant frequency: a second-order generalised integrator with
a frequency-locked loop (SOGI-FLL), bounded, frozen without excitation, with a convergence guard.

Method: P. Rodriguez, A. Luna, I. Candela, R. Mujal, R. Teodorescu, F. Blaabjerg,
"Multiresonant frequency-locked loop for grid synchronization of power converters under
distorted grid conditions", IEEE Trans. Ind. Electron. 58(1):127-138, 2011, and the same
authors' normalised FLL gain in IEEE Trans. Power Electron. 27(1):99-112, 2012. Continuous
form, input ``u``, estimate ``w`` (docs/control.md "A basis whose frequency is learnt")::

    v'  = k w (u - v) - w q          (SOGI: v in phase with u's component at w,
    q'  = w v                         q the same in quadrature, both of unit gain at w)
    eps = u - v
    w'  = -gamma k w eps q / (v^2 + q^2)                       (normalised FLL)

Averaged over a period of ``u = V sin(w0 t)``, ``eps q = V^2 (w - w0) / (k w0)`` near lock, so
the normalised FLL is the linear first-order ``w' = -gamma (w - w0)``: its settling does not
depend on the amplitude (time constant ``1 / gamma``).

Sampled: the SOGI by the bilinear transform with the frequency pre-warped
(``w_p = (2/h) tan(w h / 2)``), so that the discrete resonator's peak, and the lock, sit at
exactly ``w``; the FLL by forward Euler. The additions for a control law:

* bounded: ``w`` clipped to ``[w_min, w_max]``, its rate to ``gamma (w_max - w_min)``;
* frozen: while the amplitude ``sqrt(v^2 + q^2)`` is below ``amp_min`` nothing is updated
  (the estimate, its statistics, the lock);
* guard: the spread of ``w`` about its local trend, over ``guard_window_s`` (exponential
  weights ``a = h / guard_window_s``): ``m += a (w - m)``, ``d = w - m`` (the lag of a mean,
  constant on a steady ramp), ``m_d += a (d - m_d)``,
  ``s2 += a (min((d - m_d)^2, (4 guard_std)^2) - s2)`` (capped, so that recovering from a
  transient takes about ``guard_window_s ln 16``). Locked while ``sqrt(s2) < guard_std`` and
  ``w`` is not on a bound, unlocked above ``2 guard_std`` (hysteresis). Unlocked, the frequency
  handed to the basis is the fixed fallback ``w_fix``. A chirp tracked with a constant lag
  keeps the lock; a random walk (white noise) or a jump loses it;
* the basis frequency ``w_b`` follows its target (estimate or fallback) at most at
  ``rate_max``; the basis phase ``theta' = w_b`` is integrated, so the basis stays continuous
  whatever ``w_b`` does and the adaptive weights keep their meaning.

State (``FREQ_STATE``): v, q, u_prev, w, m, s2, locked, w_b, theta, m_d. Pure and numba-njit.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from firmware_py.config.law import FrequencyConfig

__all__ = ["FrequencyConfig", "FREQ_STATE", "FREQ_DIAG", "N_FREQ", "freq_params", "freq_init",
           "freq_step", "FrequencyEstimator", "SIGNAL_CODES"]

FREQ_STATE = ("v", "q", "u_prev", "w_hat", "w_mean", "w_spread2", "locked", "w_basis", "theta",
              "w_lag")
N_FREQ = len(FREQ_STATE)
FREQ_DIAG = ("w_hat", "w_basis", "locked", "freq_amp")
SIGNAL_CODES: dict[str, int] = {"e_w": 0, "e": 1, "disturbance": 2}
# indices into the parameter vector of freq_step
_K, _G, _AMIN, _RATE, _A, _STD, _WMIN, _WMAX, _WFIX = range(9)


def freq_params(cfg: FrequencyConfig, w_fix: float, dt: float) -> np.ndarray:
    """The parameter vector of :func:`freq_step` for a fallback ``w_fix`` [rad/s], period dt."""
    if not cfg.w_min <= w_fix <= cfg.w_max:
        raise ValueError(f"fixed fundamental {w_fix:.6g} rad/s outside the frequency range "
                         f"[{cfg.w_min:g}, {cfg.w_max:g}]")
    if not cfg.w_max * dt < 0.5 * math.pi:
        raise ValueError(f"w_max = {cfg.w_max:g} rad/s too high for the period {dt:g} s")
    return np.array([cfg.k, cfg.gain, cfg.amp_min, cfg.rate_max,
                     min(1.0, dt / cfg.guard_window_s), cfg.guard_std, cfg.w_min, cfg.w_max,
                     w_fix])


def freq_init(cfg: FrequencyConfig, w_fix: float, out: np.ndarray) -> None:
    """Initial state: estimate at ``w_init`` (or ``w_fix``), unlocked, spread 'unknown'
    (``(4 guard_std)^2``, the cap), basis at the fallback ``w_fix``, phase 0."""
    w0 = w_fix if cfg.w_init is None else float(cfg.w_init)
    out[:] = 0.0
    out[3] = w0
    out[4] = w0
    out[5] = (4.0 * cfg.guard_std) ** 2
    out[7] = w_fix


@njit(cache=True)
def freq_step(s: np.ndarray, u: float, p: np.ndarray, dt: float, out: np.ndarray) -> float:
    """One sample ``u`` into the estimator: ``out`` = next state (module docstring).

    Returns the amplitude ``sqrt(v^2 + q^2)`` after the sample. ``s`` and ``out`` may be the
    same array.
    """
    k, gamma, amp_min, w_min, w_max = p[_K], p[_G], p[_AMIN], p[_WMIN], p[_WMAX]
    v, q, u_prev, w = s[0], s[1], s[2], s[3]
    mean, var, locked, wb, theta, lag = s[4], s[5], s[6], s[7], s[8], s[9]
    # SOGI, bilinear with pre-warping: x+ = M x + N (u + u_prev)
    wp = 2.0 / dt * math.tan(0.5 * w * dt)
    a = 0.5 * k * wp * dt
    b = 0.5 * wp * dt
    det = 1.0 + a + b * b
    v_n = ((1.0 - a - b * b) * v - 2.0 * b * q + a * (u + u_prev)) / det
    q_n = (2.0 * b * v + (1.0 + a - b * b) * q + a * b * (u + u_prev)) / det
    amp2 = v_n * v_n + q_n * q_n
    amp = math.sqrt(amp2)
    if amp >= amp_min:
        eps = u - v_n
        dw = -gamma * k * w * eps * q_n / amp2
        dw_max = gamma * (w_max - w_min)
        dw = min(max(dw, -dw_max), dw_max)
        w = min(max(w + dt * dw, w_min), w_max)
        alpha = p[_A]
        mean += alpha * (w - mean)
        dev = w - mean
        lag += alpha * (dev - lag)
        cap = 16.0 * p[_STD] * p[_STD]
        var += alpha * (min((dev - lag) ** 2, cap) - var)
        std = math.sqrt(var)
        inside = w_min < w < w_max
        if locked > 0.5:
            if std > 2.0 * p[_STD] or not inside:
                locked = 0.0
        elif std < p[_STD] and inside:
            locked = 1.0
    target = w if locked > 0.5 else p[_WFIX]
    step = p[_RATE] * dt
    theta_n = theta + wb * dt
    theta_n -= 2.0 * math.pi * math.floor(theta_n / (2.0 * math.pi))
    wb = min(max(target, wb - step), wb + step)
    out[0], out[1], out[2], out[3] = v_n, q_n, u, w
    out[4], out[5], out[6], out[7], out[8], out[9] = mean, var, locked, wb, theta_n, lag
    return amp


class FrequencyEstimator:
    """The estimator on its own (tests, figures): feed a sampled signal, get the history."""

    def __init__(self, cfg: FrequencyConfig, w_fix: float, dt: float) -> None:
        self.cfg, self.dt = cfg, float(dt)
        self.p = freq_params(cfg, w_fix, dt)
        self.state = np.empty(N_FREQ)
        freq_init(cfg, w_fix, self.state)

    def run(self, u: np.ndarray) -> dict[str, np.ndarray]:
        """Feed ``u`` sample by sample: per sample ``w_hat``, ``w_basis``, ``locked``, ``amp``
        (after that sample) and the time ``t`` of the sample."""
        u = np.asarray(u, dtype=float)
        hist = np.empty((u.size, 4))
        _run(self.state, u, self.p, self.dt, hist)
        return {"t": np.arange(u.size) * self.dt, "w_hat": hist[:, 0], "w_basis": hist[:, 1],
                "locked": hist[:, 2] > 0.5, "amp": hist[:, 3]}


@njit(cache=True)
def _run(s: np.ndarray, u: np.ndarray, p: np.ndarray, dt: float, hist: np.ndarray) -> None:
    for i in range(u.size):
        amp = freq_step(s, u[i], p, dt, s)
        hist[i, 0] = s[3]
        hist[i, 1] = s[7]
        hist[i, 2] = s[6]
        hist[i, 3] = amp
