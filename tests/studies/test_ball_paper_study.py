"""Facts of the ball paper-law study (docs/ball-paper-study.md), pinned on short runs.

All runs: the paper's scenario (eqs. 28, 30, 39, 41; K, K_w, e(0), d of Section IV-C),
model = plant, law sampled at 2 kHz with zero-order hold, RK4 plant at 4 kHz.
Failure times of this chaotic loop move by a few tenths of a second with the integration
(docs: 2.4-3.1 s adaptive, 3.5-4.4 s non-adaptive over 1 kHz .. continuous), so the
tests pin windows, not values.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from firmware_py.model.ball import ball_param_vector, ball_terms
from firmware_py.model.reference import ball_terms_np, contact_matrix_np
from hil_bench.cli.main import main as cli_main
from hil_bench.sim import build_law
from hil_bench.studies.ball_paper import (
    Case,
    case_scenario,
    inertia_sweep,
    run_case,
    singular_tilt_deg,
    summarize,
)
from hil_bench.studies.ball_paper_kinematic import kinematic_run
from hil_bench.studies.ball_paper_windup import null_dir_H, windup_series

THIN = 2.0 / 3.0


def test_case_sets_the_open_inertias_in_model_and_plant() -> None:
    sc = case_scenario(Case(js_factor=0.4, jpc=0.04, disturbance=False, e0_scale=0.5))
    for p in (sc.model, sc.plant.params):
        assert p.shell_inertia == pytest.approx(0.4 * 0.5 * 0.2**2)
        assert p.Jpc == 0.04
    assert sc.plant.effects.dist_amp == ()
    assert sc.initial.error[0] == pytest.approx(0.75)


def test_null_direction_is_what_H_plus_annihilates() -> None:
    rng = np.random.default_rng(3)
    pv = ball_param_vector(case_scenario(Case()).model)
    for _ in range(5):
        q1, q2, dq1, dq2 = rng.uniform(-1.0, 1.0, 4)
        H, n = null_dir_H(ball_terms(q1, q2, dq1, dq2, pv))
        assert np.linalg.norm(n) == pytest.approx(1.0)
        assert np.max(np.abs(H.T @ n)) < 1e-12 * np.max(np.abs(H))


def test_singular_tilt_of_the_point_mass_pendulum() -> None:
    assert singular_tilt_deg(0.0) == pytest.approx(41.41, abs=0.01)
    assert np.isnan(singular_tilt_deg(0.0075 + 1e-9))


def test_paper_scenario_diverges_adaptive_first() -> None:
    """Thin shell, J_pc = 0.02: the adaptive law fails within 2-4 s, the non-adaptive
    one later but within 6 s; neither follows Figs 5-6."""
    a = summarize(Case(duration_s=6.0), run_case(Case(duration_s=6.0)))
    na_case = Case(adaptive=False, duration_s=6.0)
    na = summarize(na_case, run_case(na_case))
    assert not a["completed"] and 2.0 < a["t_fail_s"] < 4.0
    assert not na["completed"] and a["t_fail_s"] < na["t_fail_s"] < 6.0
    assert a["max_abs_tau"] > 1e3  # thousands of N m before the guard stops it


@pytest.mark.parametrize("jpc", [0.0, 0.005])
def test_point_mass_or_near_singular_pendulum_fails_at_once(jpc: float) -> None:
    """Every shell inertia: with J_pc below mp (R l - l^2) = 0.0075 the loop fails
    within 0.2 s, adaptive or not."""
    rows = inertia_sweep((0.4, THIN, 2.0), (jpc,), Case(duration_s=0.5))
    assert len(rows) == 6
    assert all(not r["completed"] and r["t_fail_s"] < 0.2 for r in rows)


def test_windup_from_zero_error_goes_into_the_null_space_of_H() -> None:
    """N = 2, no disturbance, start on the reference: e_w lies (> 90 %) along null(H^T), where no
    torque acts, and dhat integrates it there: the part of D no torque can act on is
    > 10x the part it can act on and grows at every 0.5 s check until the loop fails."""
    case = Case(order=2, disturbance=False, e0_scale=0.0, duration_s=6.0)
    res = run_case(case)
    assert not res.completed and res.duration_s < 6.0
    model = case_scenario(case).model
    s = windup_series(res, ball_param_vector(model), model.R, case.order)
    t = s["t"]
    early = (t > 0.2) & (t < 2.0)
    assert np.mean(s["ew_null"][early] / s["ew"][early]) > 0.9
    i1 = int(np.searchsorted(t, 1.0))
    assert s["d_null"][i1] > 10.0 * s["d_range"][i1]
    checks = [s["d_null"][int(np.searchsorted(t, tc))] for tc in np.arange(0.5, 3.51, 0.5)]
    assert np.all(np.diff(checks) > 0)
    assert checks[-1] > 100.0 * checks[0]


def test_bounded_nonadaptive_run_leaves_the_pendulum_spinning() -> None:
    """Thin shell, J_pc = 0.04, non-adaptive: the pendulum goes over the top within about
    a second (zero dynamics), the position error reaches metres, and whatever happens
    next is caught by a guard before any value is non-finite.

    Once the pendulum spins the loop is chaotic: the last bit of a ``sin`` (glibc picks
    another variant with FMA, another libm on aarch64) moves the end of the run. Measured:
    this machine completes 20 s; with glibc's FMA/AVX2 variants off
    (``GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA``) the chart guard stops it at 14.1 s,
    on an AMD EPYC at 12.66 s, on aarch64 at 11.48 s. So neither the outcome nor the stop
    time is asserted, only what every machine shares (docs/ball-paper-study.md)."""
    case = Case(adaptive=False, jpc=0.04)
    res = run_case(case)
    row = summarize(case, res)
    assert not row["reproduces_fig"]
    assert row["max_tilt_deg"] > 150.0 and row["turns"] > 1.0
    early = res.t <= 5.0  # the tilt passes 150 deg at 1.07 s, the error 1 m before 3 s
    assert res.t[-1] > 5.0 and np.max(res.pos_err[early]) > 1.0
    tilt = np.degrees(np.arccos(np.clip(np.cos(res.meas[:, 8]) * np.cos(res.meas[:, 9]),
                                        -1.0, 1.0)))
    assert np.max(tilt[early]) > 150.0
    # the end: 20 s completed, or a guard (chart, rate, |e|, |tau|) -- never a NaN state
    assert row["completed"] or "not finite" not in row["reason"]
    for rec in (res.plant, res.meas, res.e, res.tau, res.z):
        assert np.all(np.isfinite(rec))


@pytest.mark.slow
def test_no_inertia_in_the_sweep_reproduces_figs_5_6() -> None:
    """The whole grid J_s in {2/5, 2/3, 1, 2} m R^2 x J_pc in {0 .. 0.08}: no adaptive run
    completes 20 s, and no run converges (docs/ball-paper-study.md table 1)."""
    rows = inertia_sweep()
    assert len(rows) == 48
    assert not any(r["reproduces_fig"] for r in rows)
    assert not any(r["completed"] for r in rows if r["adaptive"])
    done = [r for r in rows if r["completed"]]
    assert all(r["tail_pos_err"] > 1.0 for r in done)


@pytest.mark.slow
def test_n0_from_zero_error_stays_bounded_but_n1_diverges() -> None:
    """Pure integral action (N = 0) from zero error without disturbance tracks to a few
    mm; the same with N = 1 diverges (MODEL.md: 'from zero initial error with N = 1')."""
    c0 = Case(order=0, disturbance=False, e0_scale=0.0)
    r0 = summarize(c0, run_case(c0))
    assert r0["completed"] and r0["tail_pos_err"] < 5e-3
    c1 = replace(c0, order=1, duration_s=12.0)
    r1 = summarize(c1, run_case(c1))
    assert not r1["completed"] and 6.0 < r1["t_fail_s"] < 12.0


def test_law_under_study_is_the_paper_law() -> None:
    """The study's conclusions are about eqs. (30), (41): the law's torque equals a plain
    numpy transcription (pseudo-inverses by SVD, omega_d' by central difference along
    x' = A omega, ahat' = e t^i) at random states."""
    sc = case_scenario(Case())
    law = build_law(sc)
    pv, R = ball_param_vector(sc.model), sc.model.R
    K, Kw = np.array(sc.law.gains.K), np.array(sc.law.gains.Kw)
    rng = np.random.default_rng(7)

    def omega_d(t, x, ahat):
        ref = law.reference.at(t)
        e = ref[:5] - x
        e[[2, 4]] = (e[[2, 4]] + np.pi) % (2 * np.pi) - np.pi
        A = contact_matrix_np(x, R)
        return np.linalg.pinv(A) @ (ref[5:10] + K * e + (t ** np.arange(3)) @ ahat), e, A

    for _ in range(3):
        t = rng.uniform(1.0, 5.0)
        x = law.reference.at(t)[:5] + rng.normal(0.0, 0.2, 5)
        w, q, dq = rng.normal(0, 1, 3), rng.normal(0, 0.5, 2), rng.normal(0, 1, 2)
        z = rng.normal(0.0, 0.3, 24)
        ahat, dhat = z[:15].reshape(3, 5), z[15:].reshape(3, 3)
        wd, e, A = omega_d(t, x, ahat)
        d = 1e-6
        step = np.outer(t ** np.arange(3), e)
        dwd = (omega_d(t + d, x + d * (A @ w), ahat + d * step)[0]
               - omega_d(t - d, x - d * (A @ w), ahat - d * step)[0]) / (2 * d)
        Hoo, Hop, Hpo, Hpp, ho, hp = ball_terms_np(q, dq, pv)
        Hi = np.linalg.inv(Hoo)
        Mi = np.linalg.inv(Hpp - Hpo @ Hi @ Hop)
        H = Hi @ Hop @ Mi
        h = dwd + Hi @ (Hop @ Mi @ (Hpo @ Hi @ ho - hp) + ho)
        ts = -(A.T @ e + h + Kw * (wd - w) + (t ** np.arange(3)) @ dhat)
        tau = np.linalg.pinv(H) @ ts
        tau_law, _, diag = law.rate(t, np.concatenate([x, w, q, dq]), z)
        assert diag[0] == 0
        np.testing.assert_allclose(tau_law, tau, rtol=1e-7, atol=1e-9 * np.max(np.abs(tau)))


@pytest.mark.parametrize(("order", "t_max"), [(2, 2.5), (0, 8.0)])
def test_kinematic_step_alone_fails_from_the_papers_initial_error(order: int,
                                                                  t_max: float) -> None:
    """Step 1 only, omega = omega_d exactly (no dynamics, inertia or disturbance): the
    adaptive kinematic loop (28), (30) drives the contact chart into |v_o| -> pi/2 from
    the paper's e(0), so no inertia choice in step 2 can reproduce Fig. 6."""
    case = Case(order=order, duration_s=t_max)
    r = kinematic_run(case_scenario(case), True, order, t_max)
    assert not r["completed"] and "chart" in r["reason"]
    assert r["t_end_s"] < t_max


@pytest.mark.slow
def test_cli_quick_writes_json_and_figures(tmp_path) -> None:
    """``hil-bench study ball-paper --quick --out DIR`` in process."""
    assert cli_main(["study", "ball-paper", "--quick", "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "ball_paper_study.json").read_text())
    assert {"sweep", "windup", "e0", "rate", "kinematic", "reproducing"} <= set(data)
    assert data["reproducing"] == []
    for name in ("sweep", "errors", "windup", "e0", "kinematic", "pendulum"):
        assert (tmp_path / f"ball_paper_{name}.png").stat().st_size > 1000
