"""The ball robot law: the paper's backstepping + FAT design as a tilt cascade (law kind
``ball_robot``).

Departures from the paper's ball law (eqs. 23-41), each explained in docs/ball-robot.md:

* outputs: the centre position ``(u_b, v_b)`` only; the chart rows ``(u_o, v_o, psi)`` of
  eq. (1) are not tracked (two inputs, and the law then needs no chart: no |v_o| = pi/2 fault);
* a third backstepping step: the pendulum tilt is the virtual input that makes the shell
  roll, the joint loop (21a) is closed around a command-filtered tilt, so the pendulum is no
  longer un-stabilised zero dynamics;
* FAT terms (25), (35) on a bounded basis (``[law.basis]``, chebyshev or fourier), restricted to
  the reachable 2-D position / shell-rate errors, with sigma-modification, a norm projection
  and conditional integration while the tilt or torque saturates;
* optionally (``[law.frequency] enabled``, off by default) a learnt-frequency pair per axis
  added to that basis: ``g_c (cos theta_c, sin theta_c)``, ``theta_c' = w_b,c`` from the
  SOGI-FLL of firmware_py.control.frequency on the axis' lumped shell-acceleration
  disturbance, faded out (the fixed basis alone) while the estimate is not converged
  (ball_robot_kernels docstring, docs/control.md);
* tilt, per-axis travel, tilt-rate, torque and torque-slew limits; a singularity guard on the
  smallest singular values of the cascade gain (tilt -> shell acceleration) and of the joint
  gain ``M`` of (21a); the paper's ``sigma_min(H)`` is reported as a diagnostic;
* the position reference is evaluated from data in the kernel: the paper's circle and the
  lemniscate in closed form, other planar paths (firmware_py.control.paths) from a table of
  polynomial pieces, so no horizon for long runs; the law's reference object (what the
  simulator and the bench evaluate the error against) is the circle's closed form too
  (firmware_py.control.circle), not the paper law's integrated table, which ends.

Kernels: firmware_py/control/ball_robot_kernels.py.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from firmware_py.config.typed import require
from firmware_py.control import ball_robot_kernels as K
from firmware_py.control.ball_robot_period import BallRobotPeriod
from firmware_py.control.basis import n_basis
from firmware_py.control.circle import CircleReference
from firmware_py.control.frequency import (
    N_FREQ,
    SIGNAL_CODES,
    FrequencyConfig,
    freq_init,
    freq_params,
)
from firmware_py.control.paths import REF_CIRCLE, PathReference
from firmware_py.model.ball import ball_param_vector

if TYPE_CHECKING:
    from firmware_py.config.controller import ControllerConfig

__all__ = ["SYSTEM", "Gains", "BallRobotLaw", "make_law", "default_window_s", "BALL_ROBOT_DIAG",
           "LEARNT_FREQUENCY", "learnt_fallback"]

SYSTEM = "ball"
BALL_ROBOT_DIAG = K.BALL_ROBOT_DIAG

#: The learnt-frequency component's settings where a scenario asks for it without its own
#: (campaign law variant ``adaptive_integral_learnt``). Chosen from the law and the floor, not
#: from any campaign's draws (docs/control.md, "The ball robot's learnt frequency"): the range
#: 1-30 rad/s holds floor disturbances of 0.16-4.8 Hz; the estimate starts at the range's
#: log-centre, sqrt(30) = 5.5 rad/s (no prior); the FLL time constant 1/gain = 1 s and the
#: guard over 1 s let the component be in by the middle of a 20 s run; amp_min = 0.05 rad/s^2,
#: a disturbance that moves the shell by less than 3 mm even at 2 rad/s without any
#: cancellation (``R d / w^2``), so below it there is nothing worth learning; the rest (k,
#: guard_std) as the hoop law's shipped estimator; rate_max 3 rad/s^2 so that the basis reaches
#: a low estimate from the start point within 2 s.
LEARNT_FREQUENCY = FrequencyConfig(enabled=True, w_min=1.0, w_max=30.0, w_init=None, k=0.7,
                                   gain=1.0, amp_min=0.05, rate_max=3.0, guard_window_s=1.0,
                                   guard_std=0.1, signal="disturbance")


def learnt_fallback(cfg: FrequencyConfig) -> float:
    """Where the ball law's estimate starts and where its basis frequency rests while the
    estimate is not converged [rad/s]: ``w_init``, else the log-centre ``sqrt(w_min w_max)``
    (the learnt rows are gated out meanwhile, so this is no fixed basis frequency)."""
    return float(cfg.w_init) if cfg.w_init is not None else math.sqrt(cfg.w_min * cfg.w_max)


@dataclass(frozen=True)
class Gains:
    """``[law.gains]`` of the ball robot law.

    kp : position gain K_p of step 1 [1/s]; kw : shell-rate gain K_w of step 2 [1/s];
    filter_hz : natural frequency of the tilt command filter [Hz]; filter_zeta : its damping;
    kq, kd : joint-loop stiffness [1/s^2] and damping [1/s]; tilt_max : pendulum tilt from
    the downward vertical allowed to the command [rad]; q_max : per-axis travel of q1, q2
    [rad]; dq_max : tilt-rate limit of the command [rad/s]; gamma_pos, gamma_acc : FAT
    adaptation gains of steps 1 and 2 (multiplied by ``[law.adaptation] gain``);
    sigma_M_min : guard on sigma_min of the joint gain M [kg m^2]; bound_pos : projection
    bound of each basis function's ahat (a velocity, m/s; ``[law.adaptation] bound`` is that
    of dhat, an angular acceleration, rad/s^2); ki_p [1/s^2], ki_w [1/s^2] : integral gains
    of ``[law] integral = true`` (the ``integral`` baseline without adaptation, the
    ``adaptive_integral`` variant with it; unused otherwise),
    ``xi_p' = ki_p e_p`` added to ``v_d``, ``xi_w' = ki_w e_w`` added to ``alpha``. The
    defaults place each loop's linearised poles ``s^2 + K s + ki`` as a double pole at
    ``-K/2`` (-0.5 and -2 1/s with kp = 1, kw = 4; docs/control.md).
    """

    kp: float = 1.0
    kw: float = 4.0
    filter_hz: float = 3.0
    filter_zeta: float = 1.0
    kq: float = 400.0
    kd: float = 40.0
    tilt_max: float = 0.6
    q_max: float = 0.7
    dq_max: float = 3.0
    gamma_pos: float = 0.2
    gamma_acc: float = 2.0
    sigma_M_min: float = 1e-6
    bound_pos: float = 0.5
    ki_p: float = 0.25
    ki_w: float = 4.0

    def __post_init__(self) -> None:
        for name in ("kp", "kw", "filter_hz", "filter_zeta", "kq", "kd", "dq_max", "bound_pos"):
            value = getattr(self, name)
            require(value > 0, name, f"must be > 0, got {value!r}")
        require(0 < self.tilt_max < math.pi / 2, "tilt_max",
                f"must be in (0, pi/2) rad, got {self.tilt_max!r}")
        require(0 < self.q_max < math.pi / 2, "q_max",
                f"must be in (0, pi/2) rad, got {self.q_max!r}")
        for name in ("gamma_pos", "gamma_acc", "sigma_M_min", "ki_p", "ki_w"):
            value = getattr(self, name)
            require(value >= 0, name, f"must be >= 0, got {value!r}")


def pack_gains(g: Gains, *, gain: float = 1.0, sigma: float = 0.0, bound: float | None = None,
               tau_max: float | None = None, tau_rate_max: float | None = None,
               sigma_min: float = 1e-6, integral: bool = False) -> np.ndarray:
    """The packed gain vector ``gv`` of the kernels (indices ``GI_*``); None = unlimited.
    ``integral``: pack the integral gains ``ki_p, ki_w`` (else zero: no integral action)."""
    gv = np.zeros(K.N_GAINS)
    gv[K.GI_KP], gv[K.GI_KW] = g.kp, g.kw
    gv[K.GI_WF], gv[K.GI_ZETA] = 2.0 * math.pi * g.filter_hz, g.filter_zeta
    gv[K.GI_KQ], gv[K.GI_KD] = g.kq, g.kd
    gv[K.GI_TILT], gv[K.GI_QMAX], gv[K.GI_DQMAX] = g.tilt_max, g.q_max, g.dq_max
    gv[K.GI_GA], gv[K.GI_GD] = gain * g.gamma_pos, gain * g.gamma_acc
    gv[K.GI_SIGMA] = sigma
    gv[K.GI_BOUND] = math.inf if bound is None else bound
    gv[K.GI_TAUMAX] = math.inf if tau_max is None else tau_max
    gv[K.GI_TAURATE] = math.inf if tau_rate_max is None else tau_rate_max
    gv[K.GI_SGUARD], gv[K.GI_MGUARD] = sigma_min, g.sigma_M_min
    gv[K.GI_BOUND_POS] = g.bound_pos
    if integral:
        gv[K.GI_KIP], gv[K.GI_KIW] = g.ki_p, g.ki_w
    return gv


class BallRobotLaw:
    """Tilt-cascade backstepping + FAT law for the ball (interface of docs/api-control.md §2).

    ``z`` layout: ``[init, qc(2), qcd(2), tau_prev(2), ahat(nb, 2), dhat(nb, 2), xi_p(2),
    xi_w(2)]`` (``xi``: the integral states of the ``integral`` baseline, at ``integral_slice``),
    and with a learnt frequency (``frequency.enabled``) ``nb`` counts its two rows and
    ``K.N_LEARNT`` estimator states follow (``freq_slices``, ``learnt_slice``).
    ``diag``: see ``BALL_ROBOT_DIAG``; ``diag[1]`` is sigma_min of the cascade gain
    (tilt -> shell angular acceleration) [rad/s^2 per rad].
    """

    system = "ball"
    n_tau = 2
    diag_names = BALL_ROBOT_DIAG

    def __init__(self, pv: np.ndarray, gv: np.ndarray,
                 reference: CircleReference | PathReference, dt: float,
                 adaptive: bool = True, basis_code: int = 2, basis_order: int = 1,
                 basis_param: float = 20.0, frequency: FrequencyConfig | None = None) -> None:
        self.pv = np.ascontiguousarray(pv, dtype=np.float64)
        self.gv = np.ascontiguousarray(gv, dtype=np.float64)
        self.reference, self.dt, self.adaptive = reference, float(dt), bool(adaptive)
        self.bkind, self.border, self.bparam = int(basis_code), int(basis_order), float(basis_param)
        self.nb_fixed = int(n_basis(self.bkind, self.border))
        self.frequency = frequency if frequency is not None else FrequencyConfig()
        self.fe = bool(self.frequency.enabled)
        self.fsig = SIGNAL_CODES[self.frequency.signal]
        self.fp = np.zeros(11)
        self.diag_names = BALL_ROBOT_DIAG
        self.nb = self.nb_fixed + (K.N_LEARNT_ROWS if self.fe else 0)
        if self.fe:
            self.w_fix = learnt_fallback(self.frequency)
            # + the gate rate 1/T_g and the washout corner w_c = w_min (kernels docstring)
            self.fp = np.append(freq_params(self.frequency, self.w_fix, self.dt),
                                [1.0 / self.frequency.guard_window_s, self.frequency.w_min])
            self.diag_names = BALL_ROBOT_DIAG + K.LEARNT_DIAG
        # live setpoints (firmware_py.control.setpoint) when the reference is an operator's
        self.setpoints = None
        if isinstance(reference, PathReference):
            self.rkind, self.rp, self.rtab = (reference.kind_code, reference.params,
                                              reference.table)
            self.p0 = reference.start
        else:
            # the circle from its start, evaluated in closed form by the kernel
            self.p0 = reference.start
            self.rkind = REF_CIRCLE
            self.rp = np.array([reference.amp, reference.rate, reference.R, *self.p0])
            self.rtab = np.zeros((1, 12))
        self.n_state = K.z_size(self.nb)
        if self.fe:
            f0 = K.z_learnt(self.nb)
            self.freq_slices = (slice(f0, f0 + N_FREQ), slice(f0 + N_FREQ, f0 + 2 * N_FREQ))
            self.learnt_slice = slice(f0, f0 + K.N_LEARNT)
            self.n_state += K.N_LEARNT
        a0 = K.Z_ADAPT
        self.adapt_slices = {"ahat": slice(a0, a0 + 2 * self.nb),
                             "dhat": slice(a0 + 2 * self.nb, a0 + 4 * self.nb)}
        i0 = K.z_integral(self.nb)
        self.integral_slice = slice(i0, i0 + 4)
        # integral action is on when its gains are packed (pack_gains(..., integral=True))
        self.integral = bool(self.gv[K.GI_KIP] != 0.0 or self.gv[K.GI_KIW] != 0.0)

    def reset(self) -> np.ndarray:
        """Fresh law state (filter initialised from the first measurement)."""
        z = np.zeros(self.n_state)
        if self.fe:
            for sl in self.freq_slices:
                freq_init(self.frequency, self.w_fix, z[sl])
        return z

    def step(self, t: float, meas: np.ndarray, z: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One sampled period: ``(tau (2,) [N m], z_new, diag)``; zero torque on a fault."""
        tau, znew, diag = np.empty(2), np.empty(self.n_state), np.empty(len(self.diag_names))
        K.ball_robot_step(float(t), np.ascontiguousarray(meas, dtype=np.float64),
                          np.ascontiguousarray(z, dtype=np.float64), self.pv, self.gv,
                          self.bkind, self.border, self.nb_fixed, self.bparam, self.adaptive,
                          self.dt, self.fe, self.fp, self.fsig, self.rkind, self.rp, self.rtab,
                          tau, znew, diag)
        return tau, znew, diag

    def period_step(self, estimator: Any, limiter: Any, dt: float, meas: np.ndarray,
                    fault: Callable[[str], None],
                    advance: Callable[[float], None] | None = None) -> BallRobotPeriod | None:
        """The law's own control period (``control.interface.period_step``): one compiled
        call with the shell EKF when no live setpoints advance the reference
        (:class:`~firmware_py.control.ball_robot_period.BallRobotPeriod`); else None, the
        sampled period."""
        if self.setpoints is not None or advance is not None \
                or not BallRobotPeriod.fits(estimator):
            return None
        return BallRobotPeriod(self, estimator, limiter, dt, meas, fault)

    def desired_velocity(self, t: float, meas: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Step 1 of the cascade: ``omega_d = A_p^-1 (p_r' + K_p e_p + ahat^T phi)`` (3,),
        with ``omega_d,z = 0`` (used to start a run on the desired shell rate)."""
        from firmware_py.control.basis import basis_eval

        ref = np.empty(15)
        K.reference_position_eval(float(t), self.rkind, self.rp, self.rtab, ref)
        phi, dphi = np.empty(self.nb_fixed), np.empty(self.nb_fixed)
        basis_eval(self.bkind, self.border, self.bparam, float(t), phi, dphi)
        ahat = np.asarray(z[self.adapt_slices["ahat"]]).reshape(self.nb, 2)
        e = ref[0:2] - np.asarray(meas[0:2])
        fa = phi @ ahat[:self.nb_fixed]
        if self.fe:
            # the learnt rows: ahat's column 1 on axis 2's phase, column 2 on axis 1's
            rows = np.zeros((self.nb, 2))
            K.learnt_rows(np.ascontiguousarray(z, dtype=np.float64), K.z_learnt(self.nb),
                           0, self.fp, rows, np.zeros((self.nb, 2)))
            fa = fa + np.array([rows[0:2, 1] @ ahat[self.nb_fixed:, 0],
                                rows[0:2, 0] @ ahat[self.nb_fixed:, 1]])
        v = ref[5:7] + self.gv[K.GI_KP] * e + fa
        if self.integral:
            v = v + np.asarray(z[self.integral_slice][0:2])
        R = self.pv[2]
        return np.array([-v[1] / R, v[0] / R, 0.0])

    def rate(self, t: float, meas: np.ndarray, z: np.ndarray):
        """Not available: the command filter and slew limit are discrete-time by design."""
        raise NotImplementedError("ball_robot is a sampled law (command filter, slew limit)")


def default_window_s(reference: CircleReference | PathReference) -> float:
    """The basis window a reference calls for when ``[law.basis] window_s`` is left out:
    the period of a periodic path (circle, lemniscate), else the time the path takes to its
    end (docs/ball-robot.md, "Basis for paths")."""
    if isinstance(reference, PathReference):
        if reference.period_s is not None:
            return float(reference.period_s)
        return max(float(reference.t_end), 1.0)
    return 2.0 * math.pi / abs(reference.rate) if reference.rate != 0.0 else 20.0


def make_law(config: ControllerConfig, dt: float) -> BallRobotLaw:
    """Registry factory: the ball robot law from a controller configuration."""
    from firmware_py.control.paths import PATH_KINDS, path_from_config

    law = config.law
    gen = None
    if config.reference.kind == "setpoint":
        from firmware_py.control.setpoint import SetpointGenerator

        held = path_from_config(config.reference, config.model, law.gains)
        gen = SetpointGenerator(held.start, held.limits, dt, config.reference.timeout_s)
        ref = gen.reference
    elif config.reference.kind in PATH_KINDS:
        ref = path_from_config(config.reference, config.model, law.gains)
    elif config.reference.kind in ("rolling", "circle"):
        r = config.reference
        ref = CircleReference(config.model.R, r.x0, r.omega_amp, r.omega_rate)
    else:
        raise ValueError(f"reference.kind: {config.reference.kind!r} is not a ball reference")
    lim, ad = law.limits, law.adaptation
    b = law.basis.with_window(default_window_s(ref))
    gv = pack_gains(law.gains, gain=ad.gain, sigma=ad.sigma, bound=ad.bound,
                    tau_max=lim.tau_max, tau_rate_max=lim.tau_rate_max,
                    sigma_min=lim.sigma_min, integral=law.integral)
    out = BallRobotLaw(ball_param_vector(config.model), gv, ref, dt, adaptive=law.adaptive,
                       basis_code=b.code, basis_order=b.order, basis_param=b.param,
                       frequency=law.frequency)
    out.setpoints = gen
    return out
