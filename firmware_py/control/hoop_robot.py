"""Hoop robot variant: the paper's FAT backstepping law (eqs. 10, 16, 17) made fit for a sampled
controller that runs for hours. Departures from the paper (docs/control.md, each with a figure
in the reproduction report):

1. Pendulum damping in Step 1. The paper's ``w_d`` (10) controls ``s`` only and leaves the
   pendulum as undamped zero dynamics (MODEL.md §1). Here
   ``w_d = -(s_r' + k e) / R + c_th sin(theta) + c_dth theta'``: with ``phi' = w_d`` the hoop
   row of eq. (4) becomes a damped pendulum (linearised closed loop: all poles in the left
   half-plane for model AND true parameters, see tests/control/test_hoop_laws.py).
   ``w_d'`` then contains ``theta''``, which is affine in ``tau`` (eq. 4): it is moved into
   the control gain ``H`` (below), so still no measured acceleration is needed.
2. Bounded basis (basis.py): Fourier (adaptive feedforward cancellation of a periodic
   disturbance) or windowed Chebyshev, instead of ``t^i`` whose adaptation gain grows like
   ``t^(2N)`` and makes the sampled law diverge (MODEL.md §1).
3. Drift protection: sigma-modification and projection onto ``|dhat| <= bound``;
   adaptation gain ``gamma``; adaptation frozen while the torque saturates (anti-windup).
4. Torque and slew-rate limits; a singularity guard on ``|H|`` (fault, zero torque).

Exact Step 2 with the modified ``w_d`` (eq. 4 solved for the accelerations,
``phi'' = p_phi + g_phi tau``, ``theta'' = p_th + g_th tau``)::

    e_w' = w_d' - phi'' = h + H tau + d
    H = c_dth g_th - g_phi = (Hop + c_dth Hoo) / Delta
    h = -(s_r'' + k e') / R + c_th cos(theta) theta' + c_dth p_th - p_phi
    tau = (R e - h - k_w e_w - dhat . phi(t)) / H                                     (17)
    dhat' = gamma (e_w phi(t) - sigma dhat)                                      (16 + sigma)

Step 1 with ``fat_step1`` (as the paper's ball Step 1, eqs. 25-30)::

    w_d = -(s_r' + k e + ahat . phi(t)) / R + c_th sin(theta) + c_dth theta'
    ahat' = gamma (e phi(t) - sigma ahat)          (its phi-part enters w_d' analytically)

Learnt frequency (``[law.frequency] enabled``, Fourier basis only): the basis is
``1, cos(k theta), sin(k theta)`` with ``theta' = w_b`` and ``w_b`` the rate-limited output of
the SOGI-FLL frequency estimator (frequency.py) run on ``e_w`` (or ``e``) every period; while
its guard reports no convergence ``w_b`` returns to the fixed fundamental ``2 pi / window_s``.

Law state ``z = [dhat (nb), ahat (nb), tau_prev]`` (+ the estimator's ``FREQ_STATE`` when the
frequency is learnt).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from firmware_py.config.typed import require
from firmware_py.control.basis import BASIS_CODES, basis_eval, fourier_phase_eval, n_basis
from firmware_py.control.blocks import guard_sigma, limit_torque, project_norm
from firmware_py.control.frequency import (
    FREQ_DIAG,
    N_FREQ,
    SIGNAL_CODES,
    FrequencyConfig,
    freq_init,
    freq_params,
    freq_step,
)
from firmware_py.control.interface import FAULT_NONE, FAULT_NONFINITE
from firmware_py.control.reference import QuinticRestToRest, quintic_eval
from firmware_py.model.hoop import HP_R, hoop_param_vector, hoop_terms

if TYPE_CHECKING:
    from firmware_py.config.controller import ControllerConfig

__all__ = ["SYSTEM", "Gains", "HoopRobotLaw", "make_law", "hoop_robot_step", "HOOP_ROBOT_DIAG"]

SYSTEM = "hoop"
HOOP_ROBOT_DIAG = ("fault", "sigma_min", "e", "e_w", "w_d", "dw_d", "tau_a", "tau_raw",
                   "saturated", "norm_dhat")


@dataclass(frozen=True)
class Gains:
    """``[law.gains]``: k, kw as eqs. (10), (17); c_th [rad/s per rad], c_dth [-] pendulum
    damping terms of the modified w_d (c = 0: the paper's Step 1); fat_step1: add the FAT
    term ``ahat . phi`` to Step 1 as the paper does for the ball (eq. 30)."""

    k: float = 18.0
    kw: float = 35.0
    c_th: float = 1.0
    c_dth: float = -0.2
    fat_step1: bool = True

    def __post_init__(self) -> None:
        require(self.k > 0, "k", f"must be > 0, got {self.k!r}")
        require(self.kw > 0, "kw", f"must be > 0, got {self.kw!r}")
        require(-0.5 < self.c_dth < 0.5, "c_dth", f"must be in (-0.5, 0.5), got {self.c_dth!r}")


@njit(cache=True)
def hoop_robot_step(t: float, meas: np.ndarray, z: np.ndarray, pv: np.ndarray, k: float,
                    kw: float, c_th: float, c_dth: float, fat1: bool, bkind: int, border: int,
                    bparam: float, adaptive: bool, gamma: float, sigma: float, bound: float,
                    tau_max: float, rate_max: float, sigma_guard: float, start: float,
                    stop: float, T: float, dt: float, fe: bool, fp: np.ndarray, fsig: int,
                    tau_out: np.ndarray, z_out: np.ndarray, diag: np.ndarray) -> None:
    """One sampled period of the hoop robot law (module docstring): tau (1,), z_new, diag.
    ``fe``: learnt frequency, estimator parameters ``fp``, on ``e_w`` (fsig 0) or ``e`` (1)."""
    n = n_basis(bkind, border)
    fo = 2 * n + 1
    phi = np.empty(n)
    dphi = np.empty(n)
    if fe:
        fourier_phase_eval(border, z[fo + 8], z[fo + 7], phi, dphi)
    else:
        basis_eval(bkind, border, bparam, t, phi, dphi)
    ref = np.empty(3)
    quintic_eval(t, start, stop, T, ref)
    R = pv[HP_R]
    s, th, dph, dth = meas[0], meas[2], meas[3], meas[4]
    e = ref[0] - s
    a_phi = 0.0
    da_phi = 0.0
    if fat1:
        for i in range(n):
            a_phi += z[n + i] * phi[i]
            da_phi += z[n + i] * dphi[i]
            if adaptive:
                da_phi += gamma * (e * phi[i] - sigma * z[n + i]) * phi[i]
    w_d = -(ref[1] + k * e + a_phi) / R + c_th * math.sin(th) + c_dth * dth
    de = ref[1] + R * dph
    e_w = w_d - dph
    hoo, hop, hpo, hpp, ho, hp = hoop_terms(th, dth, pv)
    delta = hoo * hpp - hop * hpo
    p_phi = (hop * hp - hpp * ho) / delta
    p_th = (hpo * ho - hoo * hp) / delta
    H = (hop + c_dth * hoo) / delta
    h = -(ref[2] + k * de + da_phi) / R + c_th * math.cos(th) * dth + c_dth * p_th - p_phi
    tau_a = 0.0
    nd2 = 0.0
    for i in range(n):
        tau_a += z[i] * phi[i]
        nd2 += z[i] * z[i]
    for i in range(z.shape[0]):
        z_out[i] = z[i]
    for i in range(diag.shape[0]):
        diag[i] = 0.0
    diag[1] = abs(H)
    diag[2] = e
    diag[3] = e_w
    diag[4] = w_d
    diag[9] = math.sqrt(nd2)
    code = guard_sigma(abs(H), sigma_guard)
    if code != FAULT_NONE:
        diag[0] = code
        tau_out[0] = 0.0
        return
    tau_raw = (R * e - h - kw * e_w - tau_a) / H
    if not math.isfinite(tau_raw):
        diag[0] = FAULT_NONFINITE
        tau_out[0] = 0.0
        return
    tau_out[0] = tau_raw
    sat = limit_torque(tau_out, z[2 * n:2 * n + 1], tau_max, rate_max, dt)
    diag[5] = h
    diag[6] = -tau_a / H
    diag[7] = tau_raw
    diag[8] = 1.0 if sat else 0.0
    z_out[2 * n] = tau_out[0]
    if fe:
        _learn_frequency(z, z_out, fo, e, e_w, h + H * tau_out[0], adaptive, fp, fsig, dt, diag)
    if adaptive and not sat:
        for i in range(n):
            z_out[i] = z[i] + dt * gamma * (e_w * phi[i] - sigma * z[i])
            if fat1:
                z_out[n + i] = z[n + i] + dt * gamma * (e * phi[i] - sigma * z[n + i])
        project_norm(z_out[0:n], bound)
        project_norm(z_out[n:2 * n], bound)


@njit(cache=True)
def _learn_frequency(z: np.ndarray, z_out: np.ndarray, fo: int, e: float, e_w: float,
                     dew_model: float, adaptive: bool, fp: np.ndarray, fsig: int, dt: float,
                     diag: np.ndarray) -> None:
    """The estimator's period: its input is ``e_w`` (fsig 0), ``e`` (1), or (2) the lumped
    disturbance of the Step-2 error dynamics, ``d = (e_w - e_w^-) / dt - (h + H tau)^-``: what
    the last period's ``e_w`` did beyond what the model and the applied torque explain, the
    FAT's own output included (``^-``: the period before; stored as ``e_w + dt (h + H tau)``)."""
    pred = z[fo + N_FREQ]
    z_out[fo + N_FREQ] = e_w + dt * dew_model
    z_out[fo + N_FREQ + 1] = 1.0
    if not adaptive:
        return
    if fsig == 0:
        u = e_w
    elif fsig == 1:
        u = e
    else:
        u = (e_w - pred) / dt if z[fo + N_FREQ + 1] > 0.5 else 0.0
    amp = freq_step(z[fo:fo + N_FREQ], u, fp, dt, z_out[fo:fo + N_FREQ])
    diag[10], diag[11], diag[12], diag[13] = z_out[fo + 3], z_out[fo + 7], z_out[fo + 6], amp


class HoopRobotLaw:
    """The hoop robot variant (adaptive, or its non-adaptive counterpart: dhat held at 0)."""

    system = "hoop"
    n_tau = 1

    def __init__(self, pv: np.ndarray, gains: Gains, reference: QuinticRestToRest, dt: float,
                 adaptive: bool, basis_code: int, basis_order: int, basis_param: float,
                 gamma: float = 1.0, sigma: float = 0.0, bound: float | None = None,
                 tau_max: float | None = None, rate_max: float | None = None,
                 sigma_guard: float = 1e-6, frequency: FrequencyConfig | None = None) -> None:
        self.pv = np.ascontiguousarray(pv, dtype=np.float64)
        self.gains, self.reference, self.dt, self.adaptive = gains, reference, float(dt), adaptive
        self.bkind, self.border, self.bparam = int(basis_code), int(basis_order), float(basis_param)
        self.gamma, self.sigma = float(gamma), float(sigma)
        self.bound = math.inf if bound is None else float(bound)
        self.tau_max = math.inf if tau_max is None else float(tau_max)
        self.rate_max = math.inf if rate_max is None else float(rate_max)
        self.sigma_guard = float(sigma_guard)
        self.nb = int(n_basis(self.bkind, self.border))
        self.n_state = 2 * self.nb + 1
        self.frequency = frequency if frequency is not None else FrequencyConfig()
        self.fe = self.frequency.enabled
        self.w_fix = 2.0 * math.pi / self.bparam
        self.fp = np.zeros(1)
        self.fsig = SIGNAL_CODES[self.frequency.signal]
        self.diag_names = HOOP_ROBOT_DIAG
        if self.fe:
            if self.bkind != BASIS_CODES["fourier"]:
                raise ValueError("a learnt frequency needs the fourier basis")
            self.fp = freq_params(self.frequency, self.w_fix, self.dt)
            self.freq_slice = slice(self.n_state, self.n_state + N_FREQ)
            self.n_state += N_FREQ + 2  # + the disturbance signal's memory (_learn_frequency)
            self.diag_names = HOOP_ROBOT_DIAG + FREQ_DIAG
        self.adapt_slices = {"dhat": slice(0, self.nb)}
        if gains.fat_step1:
            self.adapt_slices["ahat"] = slice(self.nb, 2 * self.nb)

    def reset(self) -> np.ndarray:
        z = np.zeros(self.n_state)
        if self.fe:
            freq_init(self.frequency, self.w_fix, z[self.freq_slice])
        return z

    def step(self, t: float, meas: np.ndarray, z: np.ndarray):
        tau, znew, diag = np.empty(1), np.empty(self.n_state), np.empty(len(self.diag_names))
        g, r = self.gains, self.reference
        hoop_robot_step(t, meas, z, self.pv, g.k, g.kw, g.c_th, g.c_dth, g.fat_step1, self.bkind,
                        self.border, self.bparam, self.adaptive, self.gamma, self.sigma,
                        self.bound, self.tau_max, self.rate_max, self.sigma_guard, r.start,
                        r.stop, r.duration_s, self.dt, self.fe, self.fp, self.fsig, tau, znew,
                        diag)
        return tau, znew, diag

    def rate(self, t: float, meas: np.ndarray, z: np.ndarray):
        raise NotImplementedError("the hoop robot law is a sampled law (slew limit, anti-windup)")

    def desired_velocity(self, t: float, meas: np.ndarray, z: np.ndarray) -> np.ndarray:
        """``w_d`` of the modified Step 1 [rad/s], shape (1,)."""
        g, r = self.gains, self.reference
        ref = r.at(t)
        e = ref[0] - meas[0]
        a_phi = 0.0
        if g.fat_step1:
            phi, dphi = np.empty(self.nb), np.empty(self.nb)
            if self.fe:
                fs = z[self.freq_slice]
                fourier_phase_eval(self.border, fs[8], fs[7], phi, dphi)
            else:
                basis_eval(self.bkind, self.border, self.bparam, t, phi, dphi)
            a_phi = float(z[self.nb:2 * self.nb] @ phi)
        return np.array([-(ref[1] + g.k * e + a_phi) / self.pv[HP_R] + g.c_th * math.sin(meas[2])
                         + g.c_dth * meas[4]])


def make_law(config: ControllerConfig, dt: float) -> HoopRobotLaw:
    """Registry factory: the hoop robot variant from a controller configuration."""
    ref, law = config.reference, config.law
    b, ad, lim = law.basis, law.adaptation, law.limits
    return HoopRobotLaw(hoop_param_vector(config.model), law.gains,
                        QuinticRestToRest(ref.start, ref.stop, ref.duration_s), dt,
                        adaptive=law.adaptive, basis_code=b.code, basis_order=b.order,
                        basis_param=b.param, gamma=ad.gain, sigma=ad.sigma, bound=ad.bound,
                        tau_max=lim.tau_max, rate_max=lim.tau_rate_max,
                        sigma_guard=lim.sigma_min, frequency=law.frequency)
