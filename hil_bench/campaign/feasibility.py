"""What physics forbids: whether a draw's ball robot has the authority to track within spec.

A necessary condition, computed from the drawn scenario alone (no simulation), for any law:
the pendulum tilt, the drive torque and the contact friction that holding the reference
against the draw's floor would need, against the tilt limit, the drives' limit and ``mu``.

Model: each horizontal axis of the shell as the planar hoop-pendulum of eq. (4) linearised at
the pendulum hanging (``sin theta ~ theta`` for the harmonics), with
``Jc = Js + (m + mp) R^2`` (shell about the contact) and ``Jp = Jpc + mp l^2``::

    Hoo phi'' + Hop theta'' + b theta = T          (shell row: T external torque)
    Hpo phi'' + Hpp theta'' + b theta = tau        (pendulum row)
    Hoo = Jc - mp R l,  Hop = Jp - mp R l,  Hpo = -mp R l,  Hpp = Jp,  b = mp g l

* static: the slope torque, the Coulomb rolling resistance and the viscous one at the
  reference speed (all taken along one direction: the worst case) need
  ``sin theta_s = T_s / b`` and ``tau_s = T_s``;
* a harmonic at ``w`` that the shell must produce with angular acceleration amplitude ``a``
  (a floor disturbance to cancel, the reference's centripetal acceleration) needs
  ``theta_w = Hoo a / |b - Hop w^2|`` and ``tau_w = |Hpo a - (b - Hpp w^2) Hoo a /
  (b - Hop w^2)|``. A disturbance ``A`` at ``w`` need only be cancelled down to what the spec
  leaves: ``a = max(0, A - w^2 e_allow / R)``, ``e_allow = sqrt(2) rms_max`` (a sinusoid of
  that amplitude has the spec's RMS);
* peaks add at the worst phase: ``theta = theta_s + theta_ref + |(sum theta_w)_axes|``,
  the same for ``tau``; friction: the horizontal force ``(m + mp)(g sin(slope) + R sum a)``
  within ``mu (m + mp) g cos(slope)``.

``authority`` = the largest of ``theta / tilt_max``, ``tau / tau_max``, the friction ratio: a
draw with ``authority > 1`` cannot be tracked within the spec by any law (as far as this
linear, worst-phase estimate goes; near ``b = Hop w^2`` the linearisation says "impossible",
which is the transmission zero of the pendulum's torque to the shell).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["feasibility", "FEASIBILITY_KEYS", "draw_feasibility", "summarize_feasibility"]

FEASIBILITY_KEYS = ("tilt_need", "tilt_max", "tau_need", "tau_max", "friction_ratio",
                    "authority", "feasible")


def _law_limits(scenario: Any) -> tuple[float, float]:
    law = scenario.law
    tilt = getattr(law.gains, "tilt_max", None)
    if tilt is None:
        tilt = getattr(law.gains, "q_max", math.pi / 2)
    tau = law.limits.tau_max if law.limits.tau_max is not None else math.inf
    motors = getattr(scenario, "motors", None)
    limit = getattr(motors, "torque_limit_nm", None) if motors is not None else None
    if limit is not None:
        tau = min(tau, float(limit))
    return float(tilt), float(tau)


def feasibility(scenario: Any, rms_max: float = 0.02) -> dict[str, Any]:
    """Need and authority of a ball scenario (module docstring); ``rms_max`` [m] the spec."""
    p, fx = scenario.plant.params, scenario.plant.effects
    js = p.Js if p.Js is not None else 2.0 / 3.0 * p.m * p.R ** 2
    mt = p.m + p.mp
    jc, jp = js + mt * p.R ** 2, p.Jpc + p.mp * p.l ** 2
    hoo, hop, hpo, hpp = jc - p.mp * p.R * p.l, jp - p.mp * p.R * p.l, -p.mp * p.R * p.l, jp
    b = p.mp * p.g * p.l

    def harmonic(a: float, w: float) -> tuple[float, float]:
        den = b - hop * w * w
        if a == 0.0:
            return 0.0, 0.0
        if abs(den) < 1e-12:
            return math.inf, math.inf
        th = hoo * a / abs(den)
        return th, abs(hpo * a - (b - hpp * w * w) * hoo * a / den)

    ext = np.asarray(fx.external_torque[:2] if fx.external_torque else (0.0, 0.0), dtype=float)
    t_slope = float(np.hypot(*ext))
    ref = scenario.reference
    omega_amp = getattr(ref, "omega_amp", 0.0) if ref.kind in ("rolling", "circle") else 0.0
    omega_rate = getattr(ref, "omega_rate", 0.0) if omega_amp else 0.0
    t_static = t_slope + fx.rolling_coulomb + fx.rolling_viscous * abs(omega_amp)
    th_s = math.asin(t_static / b) if t_static < b else math.inf
    # the circle: shell rate omega_amp turning at omega_rate -> angular acceleration amp * rate
    th_ref, tau_ref = harmonic(abs(omega_amp * omega_rate), omega_rate)
    e_allow = math.sqrt(2.0) * rms_max
    th_ax, tau_ax, acc = np.zeros(2), np.zeros(2), abs(omega_amp * omega_rate)
    for axis, amp, w in zip(fx.dist_axis, fx.dist_amp, fx.dist_freq, strict=True):
        if axis > 1:
            continue
        a = max(0.0, abs(amp) - w * w * e_allow / p.R)
        th, tau = harmonic(a, w)
        th_ax[axis] += th
        tau_ax[axis] += tau
        acc += a
    tilt_need = th_s + th_ref + float(np.hypot(*th_ax))
    tau_need = t_static + tau_ref + float(np.hypot(*tau_ax))
    sin_slope = min(1.0, t_slope / (mt * p.g * p.R))
    friction = math.inf if fx.friction_mu is None else fx.friction_mu
    friction_ratio = ((sin_slope + p.R * acc / p.g) / (friction * math.sqrt(1 - sin_slope ** 2))
                      if friction > 0 else math.inf)
    tilt_max, tau_max = _law_limits(scenario)
    authority = max(tilt_need / tilt_max, tau_need / tau_max, friction_ratio)
    return {"tilt_need": tilt_need, "tilt_max": tilt_max, "tau_need": tau_need,
            "tau_max": tau_max, "friction_ratio": friction_ratio, "authority": authority,
            "feasible": bool(authority <= 1.0)}


def draw_feasibility(spec: Any, d: int) -> dict[str, Any]:
    """:func:`feasibility` of draw ``d`` of a campaign ``spec`` (its scenario as the runs get
    it, with the spec's RMS criterion as the allowance)."""
    from hil_bench.campaign.apply import scenario_for
    from hil_bench.campaign.design import draw

    sc = scenario_for(spec, draw(spec, d), spec.campaign.mode)
    rms = spec.criteria.rms_e_tail_max
    return feasibility(sc, 0.02 if rms is None else rms)


def summarize_feasibility(spec: Any, rows: list[dict[str, Any]]) -> dict[str, Any] | None:
    """Per-draw feasibility of a ball campaign's stored rows: the draws it excludes (with
    what binds), and each law's pass rate over the admitted draws only (None: not a ball
    campaign)."""
    from hil_bench.campaign import stats
    from hil_bench.campaign.apply import base_mapping

    if base_mapping(spec).get("scenario", {}).get("system") != "ball":
        return None
    draws = sorted({int(r["draw"]) for r in rows})
    per = {d: draw_feasibility(spec, d) for d in draws}
    excluded = []
    for d in draws:
        f = per[d]
        if not f["feasible"]:
            binds = max((("tilt", f["tilt_need"] / f["tilt_max"]),
                         ("torque", f["tau_need"] / f["tau_max"]),
                         ("friction", f["friction_ratio"])), key=lambda x: x[1])[0]
            excluded.append({"draw": d, "authority": f["authority"], "binds": binds,
                             "tilt_need": f["tilt_need"], "tau_need": f["tau_need"],
                             "friction_ratio": f["friction_ratio"]})
    admitted = {d for d in draws if per[d]["feasible"]}
    present = {r["law"] for r in rows}
    laws = [law for law in spec.campaign.laws if law in present] + sorted(
        present - set(spec.campaign.laws))
    return {"draws": len(draws), "excluded": excluded,
            "authority_max": max((per[d]["authority"] for d in draws), default=math.nan),
            "laws": {law: stats.pass_rate([r for r in rows if r["law"] == law
                                           and int(r["draw"]) in admitted]) for law in laws}}
