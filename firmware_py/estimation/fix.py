"""Absolute position fixes as delayed measurements of the shell EKF (docs/estimation.md,
"Position fixes").

A localizer (motion capture, UWB, a camera) measures the contact point's position at a
capture time ``t_c`` and the frame reaches the controller ``age`` seconds later.
:class:`PositionFixFilter` wraps a :class:`ShellEstimator` and keeps a state history:
per control period the posterior (nominal state, ``P``, the radius-scale block) and the
IMU frames fused in that period. A fix is gated and applied at the history entry of its
capture time and the filter re-runs the later periods from there (re-filtering), so
the fix acts on the state it measured and its correction reaches the present through
the model, not as if the robot were still where it was captured. The history is a ring
of arrays (``fix_history.History``) and the re-run one compiled call
(``fix_replay.replay_kernel``); at the fix's own period only the new fix is applied (the
period's earlier fixes are already in its stored posterior).

Measurement (contact point, controller frame, after alignment, below):
``z = p(t_k) + v(t_k) (t_c - t_k) + n``, ``n ~ N(0, sigma^2 I_2)``, ``t_k`` the last period
at or before ``t_c`` and ``v = R_s (omega_y, -omega_x)`` the rolling velocity (Montana's
eq. (1)); ``H`` picks the position block (the extrapolation over less than a period is
left out of ``H``). Gate: ``y^T S^-1 y <= chi2_2(gate_probability)``,
``S = P_pp + sigma^2 I``.

Alignment: the localizer reports ``z_L = o + Rz(phi) p`` for a contact point ``p`` in the
controller's frame. ``"configured"`` takes ``(o, phi)`` from ``[localizer]``; ``"estimate"``
fits them (2-D Procrustes: ``phi = atan2(sum p x z, sum p . z)`` on centred pairs,
``o = mean z - Rz(phi) mean p``) to the first fixes against the dead-reckoned position
at their capture times. An estimated alignment makes the start pose the origin, so it
cannot see an initial position error; a configured one can.

Radius scale state (optional): ``R_s = R s`` with ``s`` an extra scalar state. It enters
only the position propagation (``dp_k = s g_k``, ``g_k`` the period's displacement per
unit scale; its weak effect on the accelerometer model is neglected), so it is carried
as ``(s, sigma_s^2, c = cov(dx, s))`` beside the 17 states:
``c <- F c + G sigma_s^2``, ``P <- F P F^T + Q + G (F c)^T + (F c) G^T + sigma_s^2 G G^T``
with ``G`` the displacement ``g_k`` in the position rows. The IMU updates, whose ``H`` has
no column for ``s``, update the block with the 17-state update's own ``H``, ``S`` and
innovation (recomputed from the state before the frame, for the halves the gate
accepted): ``K_s = (H c)^T S^-1``, ``s += K_s y``, ``c -= K H c``,
``sigma_s^2 -= K_s H c``. A fix updates ``(dx, s)`` jointly.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from typing import Literal

import numpy as np

from firmware_py.config.localizer import LocalizerParams
from firmware_py.estimation import fix_kernels as FK
from firmware_py.estimation.estimator import ShellEstimator
from firmware_py.estimation.fix_alignment import fit_alignment, procrustes_2d
from firmware_py.estimation.fix_history import History
from firmware_py.estimation.fix_replay import SCALE_MAX, SCALE_MIN, replay_kernel
from firmware_py.estimation.gates import chi2_quantile
from firmware_py.estimation.kernels import (
    N_ERR,
    ST_ACCEL_ACCEPTED,
    ST_GYRO_ACCEPTED,
    ST_GYRO_GATED,
)
from firmware_py.estimation.types import Estimate, FixStatus, Health

__all__ = ["FixStatus", "PositionFixFilter", "procrustes_2d"]

_POS = slice(15, 17)


class PositionFixFilter:
    """A :class:`ShellEstimator` that also takes delayed position fixes (module docstring).

    Same per-period interface (``predict``, ``update_imu``, ``update_encoders``,
    ``estimate``), plus :meth:`update_fix` and :meth:`fix_status`. Everything else is
    the wrapped estimator's (``base``). ``replay``: how a fix re-runs the history,
    ``"compiled"`` (one call of ``fix_replay.replay_kernel``) or ``"python"`` (the same
    steps as a Python loop over the filter's kernels; the reference the compiled one is
    tested and benchmarked against).
    """

    def __init__(self, base: ShellEstimator, params: LocalizerParams,
                 replay: Literal["compiled", "python"] = "compiled") -> None:
        if replay not in ("compiled", "python"):
            raise ValueError(f"replay must be 'compiled' or 'python', got {replay!r}")
        self.base = base
        self.ekf = base.ekf
        self.cfg = params
        self.replay = replay
        self._R0 = float(base.params.R)
        self._s0 = float(base.cfg.rolling_radius_scale)
        self._gate = chi2_quantile(params.gate_probability, 2)
        self._rw2 = params.radius_scale_rw**2
        self._radius = params.radius_state
        self._h = History(int(math.ceil(params.max_age_s / base.dt)) + 2)
        self._s = self._s0
        self._sig = 0.0
        self._c = np.zeros(N_ERR)
        self._reset_fix_state()

    # -- lifecycle ---------------------------------------------------------------------
    def reset(self, quat0: Sequence[float] = (1.0, 0.0, 0.0, 0.0),
              position0: Sequence[float] = (0.0, 0.0),
              omega0: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        """Reset the wrapped estimator, the history, the radius state and the counters."""
        self.base.reset(quat0, position0, omega0)
        self._reset_fix_state()

    def _reset_fix_state(self) -> None:
        cfg = self.cfg
        self._s = self._s0
        self._sig = cfg.radius_scale_std**2 if self._radius else 0.0
        self._c[:] = 0.0
        self.ekf.R_shell = self._R0 * self._s
        self._h.clear(self.base.t)
        self.counts = dict.fromkeys(("accepted", "rejected_gate", "late", "invalid",
                                     "aligning", "reacquired"), 0)
        self._gated_run = 0
        self._acquired = False
        self._since_fix = 0.0
        self._align_pairs: deque[tuple[np.ndarray, np.ndarray]] = deque(
            maxlen=4 * cfg.align_fixes)
        self._set_alignment(np.asarray(cfg.origin, float), cfg.heading,
                            cfg.alignment == "configured")

    def _set_alignment(self, origin: np.ndarray, heading: float, aligned: bool) -> None:
        self._origin = origin.astype(float)
        self._heading = float(heading)
        c, s = math.cos(heading), math.sin(heading)
        self._rot_inv = np.array([[c, s], [-s, c]])     # Rz(-heading)
        self._aligned = aligned

    # -- state snapshots ---------------------------------------------------------------
    def _save(self, slot: int) -> None:
        h = self._h
        np.copyto(h.nom[slot], self.ekf.nominal)
        np.copyto(h.P[slot], self.ekf.P)
        aug = h.aug[slot]
        aug[0] = self._s
        aug[1] = self._sig
        aug[2:] = self._c

    def _load(self, slot: int) -> None:
        h = self._h
        np.copyto(self.ekf.nominal, h.nom[slot])
        np.copyto(self.ekf.P, h.P[slot])
        self._s = float(h.aug[slot, 0])
        self._sig = float(h.aug[slot, 1])
        self._c[:] = h.aug[slot, 2:]
        self.ekf.R_shell = self._R0 * self._s

    def exercise_kernels(self) -> None:
        """Call every compiled kernel of the fix fusion once (a first call compiles it or
        loads it from the cache): a period, then a fix at the previous one, re-run to the
        present, whatever the alignment. Changes this filter's state and alignment: call
        it on a scratch filter (``runtime.build.warm_up``)."""
        self._set_alignment(self._origin, self._heading, True)
        self.predict()
        self.update_imu(np.zeros(3), np.array([0.0, 0.0, self.ekf.g]), self.base.t)
        p = np.empty(2)
        FK.contact_at(self.ekf.nominal, self.ekf.R_shell, 0.0, p)
        z = np.linalg.solve(self._rot_inv, p) + self._origin
        self.update_fix(float(z[0]), float(z[1]), 0.01, self.base.dt)

    # -- per period --------------------------------------------------------------------
    def predict(self, dt: float | None = None) -> None:
        """The wrapped ``predict`` (same contract), recorded in the history."""
        base = self.base
        dt = base.dt if dt is None else float(dt)
        p_before = self.ekf.nominal[16:18].copy()
        h = self._h
        self._save(h.slot(h.n - 1))
        base.predict(dt)                  # validates dt; dt = 0 changes nothing
        if dt == 0.0:
            return
        if self._radius:
            self._aug_predict_dt(p_before, dt)
        h.push(base.t, dt)
        self._since_fix += dt
        self._supervise()

    def update_imu(self, gyro: np.ndarray | Sequence[float], accel: np.ndarray | Sequence[float],
                   t: float, mag: np.ndarray | Sequence[float] | None = None) -> bool:
        """The wrapped ``update_imu`` (same contract); the frame is kept for re-filtering."""
        base = self.base
        n0 = base.counts["imu_frames"]
        if self._radius:
            nom_b, P_b = self.ekf.nominal.copy(), self.ekf.P.copy()
        ok = base.update_imu(gyro, accel, t, mag)
        if base.counts["imu_frames"] > n0:
            m = None if mag is None or not base.imu.magnetometer else np.array(mag, float)
            g, a = np.array(gyro, float), np.array(accel, float)
            self._h.add_imu(g, a, m, base.reacquired)
            if self._radius:
                self._aug_imu(nom_b, P_b, g, a, self._imu_status(base.reacquired))
        return ok

    def update_encoders(self, q: Sequence[float], dq: Sequence[float], t: float) -> bool:
        """The wrapped ``update_encoders``."""
        return self.base.update_encoders(q, dq, t)

    def estimate(self) -> Estimate:
        """The wrapped estimator's estimate (fixes act on its state)."""
        return self.base.estimate()

    def health(self) -> Health:
        """The wrapped estimator's health (``localizer_stale`` is one of its faults)."""
        return self.base.health()

    @property
    def rolling_radius(self) -> float:
        """Effective rolling radius [m] (``R s`` with the current scale estimate)."""
        return self.ekf.R_shell

    def __getattr__(self, name: str):
        return getattr(self.base, name)

    # -- the radius-scale block ----------------------------------------------------------
    def _imu_status(self, reacquired: bool) -> int:
        """Which halves of the last IMU frame the filter accepted (its distances d2).
        A re-acquired gyro (accepted on its retry, ``reacquire``) does not count: the
        block's update recomputes the frame from the state before it, without the
        opened covariance, so it leaves that gyro out (an approximation, rare)."""
        d2, gate = self.ekf.d2, self.ekf.gate
        return ((ST_GYRO_ACCEPTED if d2[0] <= gate and not reacquired else 0)
                | (ST_ACCEL_ACCEPTED if d2[1] <= gate else 0))

    def _aug_imu(self, nom_b: np.ndarray, P_b: np.ndarray, g: np.ndarray, a: np.ndarray,
                 status: int) -> None:
        """The radius-scale block through one IMU frame (magnetometer updates, off by
        default, leave it unchanged: an approximation)."""
        ekf, base = self.ekf, self.base
        sig, ds = FK.aug_imu_update(nom_b, P_b, self._c, self._sig, base._mount @ g,
                                    base._mount @ a, status, ekf.gyro_var, ekf.accel_var,
                                    ekf.lever_arm, ekf.R_shell, ekf.g)
        self._sig = sig
        self._set_scale(self._s + ds)

    def _set_scale(self, s: float) -> None:
        self._s = min(max(s, SCALE_MIN), SCALE_MAX)
        self.ekf.R_shell = self._R0 * self._s

    # -- fixes ---------------------------------------------------------------------------
    def update_fix(self, x: float, y: float, std: float, age: float) -> str:
        """Fuse a fix ``(x, y)`` [m] in the localizer's frame with standard deviation ``std``
        [m], captured ``age`` [s] before the current period.

        Returns what happened: ``"accepted"``, ``"rejected_gate"``, ``"late"``,
        ``"invalid"`` or ``"aligning"`` (each counted in :meth:`fix_status`).
        """
        counts = self.counts
        vals = (x, y, std, age)
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in vals) \
                or std < 0.0 or age < -0.5 * self.base.dt:
            counts["invalid"] += 1
            return "invalid"
        age = max(float(age), 0.0)
        tc = self.base.t - age
        h = self._h
        j = h.entry_at(tc) if age <= self.cfg.max_age_s else None
        if j is None:
            counts["late"] += 1
            return "late"
        z_loc = np.array([x, y], dtype=float)
        if not self._aligned:
            self._collect(z_loc, j, tc)
            counts["aligning"] += 1
            return "aligning"
        z = self._rot_inv @ (z_loc - self._origin)
        r_var = max(float(std), self.cfg.min_std_m) ** 2
        sl = h.slot(j)
        dtc = tc - float(h.t[sl])
        for attempt in range(2):
            live = j == h.n - 1
            nom, P, s = ((self.ekf.nominal, self.ekf.P, self._s) if live
                         else (h.nom[sl], h.P[sl], float(h.aug[sl, 0])))
            d2 = self._innovation(nom, P, s, z, r_var, dtc)
            if d2 <= self._gate:
                break
            if attempt == 0:
                self._gated_run += 1
            if attempt == 1 or (self._acquired and self._gated_run < self.cfg.reacquire_after):
                counts["rejected_gate"] += 1
                return "rejected_gate"
            self._inflate()      # the fix that triggered it counts as accepted if it now fits
        self._refilter(j, h.add_fix(j, z, r_var, dtc))
        counts["accepted"] += 1
        self._gated_run = 0
        self._acquired = True
        self._since_fix = min(self._since_fix, age)
        self._supervise()
        return "accepted"

    def _contact(self, nom: np.ndarray, s: float, dtc: float) -> np.ndarray:
        out = np.empty(2)
        FK.contact_at(nom, self._R0 * s, dtc, out)
        return out

    def _innovation(self, nom: np.ndarray, P: np.ndarray, s: float, z: np.ndarray,
                    r_var: float, dtc: float) -> float:
        return float(FK.fix_innovation(nom, P, self._R0 * s, z, r_var, dtc, np.empty(2)))

    def _apply_fix(self, z: np.ndarray, r_var: float, dtc: float) -> bool:
        """The joint (dx, s) update at the live state; False if gated (a replayed fix)."""
        d2, sig, ds = FK.fix_update(self.ekf.nominal, self.ekf.P, self._c, self._sig,
                                    self._R0 * self._s, z, r_var, dtc, self._gate)
        if not d2 <= self._gate:
            return False
        self._sig = sig
        if self._radius:
            self._set_scale(self._s + ds)
        return True

    def _refilter(self, j: int, first: int) -> None:
        """Re-run the history from entry ``j`` to the present: at ``j`` its fixes from
        index ``first`` on (the earlier ones are in its posterior), at each later period
        the prediction, its IMU frames and all its fixes."""
        if self.replay == "python":
            self._refilter_python(j, first)
            return
        ekf, base, h = self.ekf, self.base, self._h
        self._s, self._sig = replay_kernel(
            j, h.n, h.head, h.depth, h.dt, h.nom, h.P, h.aug, h.n_imu, h.imu, h.n_fix, h.fix,
            first, ekf.nominal, ekf.P, ekf.F, ekf._H3, ekf._S3, ekf.d2, self._c, self._s,
            self._sig, self._radius, self._R0, ekf.jerk_psd, ekf.gyro_rw_psd,
            ekf.accel_rw_psd, base._mount, base._sat_g, base._sat_a, ekf.gyro_var,
            ekf.accel_var, ekf.mag_var, ekf.mag_field, ekf.gate, ekf.lever_arm, ekf.g,
            self._gate, self._rw2, base._reacq_omega_var, base._reacq_alpha_var)
        ekf.R_shell = self._R0 * self._s

    def _refilter_python(self, j: int, first: int) -> None:
        """:meth:`_refilter` as a Python loop over the filter's kernels (the reference)."""
        h = self._h
        last = h.n - 1
        if j < last:
            self._load(h.slot(j))
        ekf, base = self.ekf, self.base
        for k in range(j, last + 1):
            sl = h.slot(k)
            if k > j:
                p_before = ekf.nominal[16:18].copy()
                dt = float(h.dt[sl])
                ekf.predict(dt)
                if self._radius:
                    self._aug_predict_dt(p_before, dt)
                for i in range(int(h.n_imu[sl])):
                    row = h.imu[sl, i]
                    g, a = row[0:3].copy(), row[3:6].copy()
                    if self._radius:
                        nom_b, P_b = ekf.nominal.copy(), ekf.P.copy()
                    st = ekf.update_imu_frame(g, a, base._mount, base._sat_g, base._sat_a)
                    if row[10] != 0.0 and st & ST_GYRO_GATED:
                        base.reacquire_gyro(g)
                    if self._radius:
                        self._aug_imu(nom_b, P_b, g, a, st)
                    if row[9] != 0.0:
                        ekf.update_mag(base._mount @ row[6:9])
            for i in range(first if k == j else 0, int(h.n_fix[sl])):
                f = h.fix[sl, i]
                self._apply_fix(f[0:2].copy(), float(f[2]), float(f[3]))
            if k < last:
                self._save(sl)

    def _aug_predict_dt(self, p_before: np.ndarray, dt: float) -> None:
        FK.aug_predict(self.ekf.nominal, p_before, self.ekf.P, self.ekf.F, self._c, self._s,
                       self._sig)
        self._sig += self._rw2 * dt

    def _inflate(self) -> None:
        """Open the position covariance (lost or never acquired): every snapshot and now."""
        add = self.cfg.reacquire_std_m**2
        self._h.inflate_position(add)
        self.ekf.P[15, 15] += add
        self.ekf.P[16, 16] += add
        self._gated_run = 0
        self.counts["reacquired"] += 1

    def _collect(self, z_loc: np.ndarray, j: int, tc: float) -> None:
        h = self._h
        sl = h.slot(j)
        live = j == h.n - 1
        nom = self.ekf.nominal if live else h.nom[sl]
        s = self._s if live else float(h.aug[sl, 0])
        self._align_pairs.append((self._contact(nom, s, tc - float(h.t[sl])), z_loc))
        if len(self._align_pairs) < self.cfg.align_fixes:
            return
        fit = fit_alignment(self._align_pairs, self.cfg.align_min_span_m)
        if fit is not None:
            self._set_alignment(*fit, True)

    # -- supervision -----------------------------------------------------------------------
    def _supervise(self) -> None:
        limit = self.cfg.fault_after_s
        if limit is not None and self._since_fix > limit and self.base.fault_reason is None:
            self.base.fault_reason = "localizer_stale"

    @property
    def degraded(self) -> bool:
        """No accepted fix for ``degraded_after_s`` (or none since the start)."""
        return self._since_fix > self.cfg.degraded_after_s

    def fix_status(self) -> FixStatus:
        """Counters and flags of the fix fusion."""
        c = self.counts
        return FixStatus(
            accepted=c["accepted"], rejected_gate=c["rejected_gate"], late=c["late"],
            invalid=c["invalid"], aligning=c["aligning"], reacquired=c["reacquired"],
            degraded=self.degraded, aligned=self._aligned, since_fix_s=self._since_fix,
            radius_scale=self._s, radius_scale_std=math.sqrt(self._sig),
            alignment_origin=(float(self._origin[0]), float(self._origin[1])),
            alignment_heading=self._heading)
