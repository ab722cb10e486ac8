"""Planar path references for the ball robot law: line, lemniscate, waypoints, path files.

Every path is built once, at load, into data the law kernel evaluates
(firmware_py/control/path_kernels.py): a lemniscate in closed form, everything else a table
of polynomial pieces. The construction uses only +, -, *, / and ``math.sqrt`` in a fixed
order (no solvers, no BLAS), so a path built on one machine has the same bits on another.

Feasible by construction (docs/ball-robot.md, "Paths"): the time parametrisation respects
the speed, acceleration and jerk limits of :class:`PathLimits`, whose defaults are derived
from the model (:func:`robot_limits`). The one motion primitive is a smooth velocity
transition of duration ``T`` from ``v_a`` to ``v_a + dv`` (a vector):

    p(tau) = p0 + v_a tau + dv T (s^3 - s^4 / 2),   s = tau / T
    p'     = v_a + dv (3 s^2 - 2 s^3),   |p''| <= 1.5 |dv| / T,   |p'''| <= 6 |dv| / T^2

so ``T = max(1.5 |dv| / a_max, sqrt(6 |dv| / j_max))``. Along a segment it changes the speed
(``dv`` along the segment); at a waypoint it turns the velocity from ``c u_in`` to
``c u_out`` (a corner blend), passing the waypoint at ``0.09375 T |dv|``, which
``corner_tolerance`` bounds (0: stop at every waypoint). A file of ``t, x, y`` samples is
fitted once by a clamped cubic spline (a tridiagonal solve in fixed order) and checked
against the limits; what exceeds them is refused with the row and the limit.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from firmware_py.config.typed import ConfigError, require
from firmware_py.control.path_kernels import N_PIECE_COLS, lemniscate_eval, pieces_eval

__all__ = ["PathLimits", "PATH_KINDS", "ResolvedLimits", "robot_limits", "resolve_limits",
           "PathReference", "plan_waypoints", "spline_pieces", "read_path_csv",
           "path_from_config", "REF_CIRCLE", "REF_LEMNISCATE", "REF_PIECES"]

PATH_KINDS = ("line", "lemniscate", "waypoints", "path_file", "setpoint")
REF_CIRCLE, REF_LEMNISCATE, REF_PIECES = 0, 1, 2
BLEND_DEV = 0.09375          # integral of (3 s^2 - 2 s^3) over s in [0, 1/2]
DEFAULT_SPEED_MAX = 1.0      # m/s: a lab default, not a limit of the pendulum (docs)


@dataclass(frozen=True)
class PathLimits:
    """``[reference.limits]``: speed [m/s], acceleration [m/s^2] and jerk [m/s^3] limits of
    a path; None derives them from the model (:func:`robot_limits`) with ``acc_share``, the
    fraction of the pendulum's acceleration at ``tilt_max`` (and of its jerk at ``dq_max``)
    a path may use; the rest is left to the feedback, slopes and disturbances."""

    speed_max: float | None = None
    acc_max: float | None = None
    jerk_max: float | None = None
    acc_share: float = 0.5

    def __post_init__(self) -> None:
        for name in ("speed_max", "acc_max", "jerk_max"):
            value = getattr(self, name)
            require(value is None or value > 0, name, f"must be > 0, got {value!r}")
        require(0 < self.acc_share <= 1, "acc_share", f"must be in (0, 1], got {self.acc_share!r}")


@dataclass(frozen=True)
class ResolvedLimits:
    """Limits a path is planned and checked with."""

    speed: float
    acc: float
    jerk: float


def _sym2_max_eig(a: float, b: float, d: float) -> float:
    """Largest eigenvalue of the symmetric ``[[a, b], [b, d]]`` (closed form)."""
    h = 0.5 * (a - d)
    return 0.5 * (a + d) + math.sqrt(h * h + b * b)


def robot_limits(model: Any, tilt_max: float, dq_max: float) -> tuple[float, float]:
    """``(a_tilt, j_tilt)``: centre acceleration [m/s^2] the pendulum produces at
    ``tilt_max``, and its rate [m/s^3] at the tilt-rate limit ``dq_max``, in the weakest
    direction, quasi-statically at rest (docs/ball-robot.md, "Paths").

    Shell rows of eq. (2) at ``q = q' = 0``: ``H_oo,xy alpha = m_p g l (sin q2, sin q1 cos q2)``;
    the centre accelerates at ``R |alpha|`` (``A_p`` is ``R`` times a rotation), so
    ``a = R m_p g l sin(tilt) / lambda_max(H_oo,xy)`` and ``da/dtilt <= R m_p g l / lambda_max``.
    """
    from firmware_py.model.ball import ball_param_vector, ball_terms_into

    W = np.empty((5, 6))
    ball_terms_into(0.0, 0.0, 0.0, 0.0, ball_param_vector(model), W)
    lam = _sym2_max_eig(float(W[0, 0]), 0.5 * (float(W[0, 1]) + float(W[1, 0])), float(W[1, 1]))
    k = model.R * model.mp * model.g * model.l / lam
    return k * math.sin(tilt_max), k * dq_max


def resolve_limits(lim: PathLimits, model: Any, gains: Any) -> ResolvedLimits:
    """The limits of ``[reference.limits]``, the missing ones from :func:`robot_limits`."""
    a_tilt, j_tilt = robot_limits(model, gains.tilt_max, gains.dq_max)
    return ResolvedLimits(
        speed=lim.speed_max if lim.speed_max is not None else DEFAULT_SPEED_MAX,
        acc=lim.acc_max if lim.acc_max is not None else lim.acc_share * a_tilt,
        jerk=lim.jerk_max if lim.jerk_max is not None else lim.acc_share * j_tilt)


# ---------------------------------------------------------------------------- pieces
def _transition_time(dv: float, lim: ResolvedLimits) -> float:
    """Shortest ``T`` of a velocity transition of size ``|dv|`` within ``lim``."""
    if dv <= 0.0:
        return 0.0
    return max(1.5 * dv / lim.acc, math.sqrt(6.0 * dv / lim.jerk))


def _transition_row(t0: float, T: float, p0: tuple[float, float], va: tuple[float, float],
                    dv: tuple[float, float]) -> list[float]:
    """Power-basis row of the smooth velocity transition (module docstring)."""
    row = [t0, T]
    for ax in range(2):
        row += [p0[ax], va[ax], 0.0, dv[ax] / (T * T), -0.5 * dv[ax] / (T * T * T)]
    return row


def _const_velocity_row(t0: float, T: float, p0: tuple[float, float],
                        v: tuple[float, float]) -> list[float]:
    return [t0, T, p0[0], v[0], 0.0, 0.0, 0.0, p0[1], v[1], 0.0, 0.0, 0.0]


def _bisect_max(ok, lo: float, hi: float, n: int = 60) -> float:
    """Largest ``x`` in ``[lo, hi]`` with ``ok(x)`` (``ok`` monotone, ``ok(lo)`` true)."""
    if ok(hi):
        return hi
    for _ in range(n):
        mid = 0.5 * (lo + hi)
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return lo


def plan_waypoints(points: list[tuple[float, float]], speed: float, tolerance: float,
                   lim: ResolvedLimits, where: str = "reference") -> np.ndarray:
    """Piece table through ``points`` (the first is the start), from rest to rest.

    Corner speeds ``c_i`` are the largest whose blend passes within ``tolerance`` of the
    waypoint and fits the segments; each segment then accelerates to the largest cruise speed
    ``<= speed`` that fits, and slows for the next corner. Raises :class:`ConfigError` naming
    the point for a zero-length segment or a speed above the limit.
    """
    require(speed > 0, f"{where}.speed", f"must be > 0, got {speed!r}")
    require(speed <= lim.speed, f"{where}.speed",
            f"{speed!r} m/s is above the speed limit {lim.speed:g} m/s")
    require(tolerance >= 0, f"{where}.corner_tolerance", f"must be >= 0, got {tolerance!r}")
    require(len(points) >= 2, f"{where}.points", "a path needs at least one point to go to")
    pts = [(float(x), float(y)) for x, y in points]
    n = len(pts)
    L, U = [], []
    for i in range(n - 1):
        dx, dy = pts[i + 1][0] - pts[i][0], pts[i + 1][1] - pts[i][1]
        d = math.sqrt(dx * dx + dy * dy)
        require(d > 1e-6, f"{where}.points",
                f"point {i + 1} {pts[i + 1]} repeats point {i} (a segment of length {d:.3g} m)")
        L.append(d)
        U.append((dx / d, dy / d))
    # |u_out - u_in| at each point (0 at the ends, which are at rest)
    turn = [0.0] * n
    for i in range(1, n - 1):
        ex, ey = U[i][0] - U[i - 1][0], U[i][1] - U[i - 1][1]
        turn[i] = math.sqrt(ex * ex + ey * ey)

    def blend_T(i: int, c: float) -> float:
        return _transition_time(c * turn[i], lim)

    def blend_len(i: int, c: float) -> float:
        return 0.5 * c * blend_T(i, c)

    def trans_len(a: float, b: float) -> float:
        return 0.5 * (a + b) * _transition_time(abs(a - b), lim)

    c = [0.0] * n
    for i in range(1, n - 1):
        if turn[i] == 0.0:
            c[i] = speed
        else:
            c[i] = _bisect_max(lambda v, i=i: BLEND_DEV * blend_T(i, v) * v * turn[i]
                               <= tolerance, 0.0, speed)

    def seg_ok(i: int, a: float, b: float) -> bool:
        return blend_len(i, a) + blend_len(i + 1, b) + trans_len(a, b) <= L[i]

    def lower(i: int, hi_first: bool) -> None:
        """Make segment i fit by lowering the faster end, then the other if need be."""
        j, k = (i, i + 1) if hi_first else (i + 1, i)

        def ok_j(v: float) -> bool:
            return seg_ok(i, v, c[i + 1]) if j == i else seg_ok(i, c[i], v)

        if not ok_j(0.0):
            c[j] = 0.0

            def ok_k(v: float) -> bool:
                return seg_ok(i, c[i], v) if k == i + 1 else seg_ok(i, v, c[i + 1])

            c[k] = _bisect_max(ok_k, 0.0, c[k])
        else:
            c[j] = _bisect_max(ok_j, 0.0, c[j])

    for _ in range(4 * n + 10):                      # lower corner speeds until all fit
        changed = False
        for i in range(n - 1):
            if not seg_ok(i, c[i], c[i + 1]):
                lower(i, c[i] >= c[i + 1])
                changed = True
        if not changed:
            break
    rows: list[list[float]] = []
    t = 0.0
    for i in range(n - 1):
        ux, uy = U[i]
        a, b = c[i], c[i + 1]
        s0 = blend_len(i, a)
        avail = L[i] - s0 - blend_len(i + 1, b)
        vc = _bisect_max(lambda v, a=a, b=b, avail=avail: trans_len(a, v) + trans_len(v, b)
                         <= avail, max(a, b), speed)
        cruise = avail - trans_len(a, vc) - trans_len(vc, b)
        s = s0
        for v_from, v_to in ((a, vc), (None, None), (vc, b)):
            p0 = (pts[i][0] + ux * s, pts[i][1] + uy * s)
            if v_from is None:
                if cruise > 0.0 and vc > 0.0:
                    T = cruise / vc
                    rows.append(_const_velocity_row(t, T, p0, (vc * ux, vc * uy)))
                    t += T
                    s += cruise
                continue
            T = _transition_time(abs(v_to - v_from), lim)
            if T > 0.0:
                dv = v_to - v_from
                rows.append(_transition_row(t, T, p0, (v_from * ux, v_from * uy),
                                            (dv * ux, dv * uy)))
                t += T
                s += trans_len(v_from, v_to)
        if i + 1 < n - 1 and b > 0.0:                # corner blend at point i + 1
            T = blend_T(i + 1, b)
            un = U[i + 1]
            if T > 0.0:
                p0 = (pts[i + 1][0] - ux * 0.5 * b * T, pts[i + 1][1] - uy * 0.5 * b * T)
                rows.append(_transition_row(t, T, p0, (b * ux, b * uy),
                                            (b * (un[0] - ux), b * (un[1] - uy))))
                t += T
    rows.append(_const_velocity_row(t, math.inf, pts[-1], (0.0, 0.0)))
    return np.ascontiguousarray(np.array(rows, dtype=np.float64))


def _thomas(sub: list[float], diag: list[float], sup: list[float], rhs: list[float]
            ) -> list[float]:
    """Tridiagonal solve in a fixed order (forward elimination, back substitution)."""
    n = len(diag)
    cp, dp = [0.0] * n, [0.0] * n
    cp[0], dp[0] = sup[0] / diag[0], rhs[0] / diag[0]
    for i in range(1, n):
        m = diag[i] - sub[i] * cp[i - 1]
        cp[i] = sup[i] / m if i < n - 1 else 0.0
        dp[i] = (rhs[i] - sub[i] * dp[i - 1]) / m
    x = [0.0] * n
    x[-1] = dp[-1]
    for i in range(n - 2, -1, -1):
        x[i] = dp[i] - cp[i] * x[i + 1]
    return x


def _clamped_second_derivatives(t: list[float], y: list[float]) -> list[float]:
    """Second derivatives at the knots of the cubic spline with zero end slopes."""
    n = len(t)
    h = [t[i + 1] - t[i] for i in range(n - 1)]
    sub, diag, sup, rhs = [0.0] * n, [0.0] * n, [0.0] * n, [0.0] * n
    diag[0], sup[0] = 2.0 * h[0], h[0]
    rhs[0] = 6.0 * ((y[1] - y[0]) / h[0])
    for i in range(1, n - 1):
        sub[i], diag[i], sup[i] = h[i - 1], 2.0 * (h[i - 1] + h[i]), h[i]
        rhs[i] = 6.0 * ((y[i + 1] - y[i]) / h[i] - (y[i] - y[i - 1]) / h[i - 1])
    sub[n - 1], diag[n - 1] = h[n - 2], 2.0 * h[n - 2]
    rhs[n - 1] = 6.0 * (0.0 - (y[n - 1] - y[n - 2]) / h[n - 2])
    return _thomas(sub, diag, sup, rhs)


def spline_pieces(t: list[float], x: list[float], y: list[float], lim: ResolvedLimits,
                  where: str = "reference.file") -> np.ndarray:
    """Piece table of the clamped cubic spline through ``(t_k, x_k, y_k)`` (at rest at both
    ends), then held; refused (:class:`ConfigError` naming the row) where it exceeds ``lim``."""
    n = len(t)
    for k in range(n - 1):                           # a jump: faster than the limit on average
        v = math.hypot(x[k + 1] - x[k], y[k + 1] - y[k]) / (t[k + 1] - t[k])
        if v > lim.speed:
            raise ConfigError(f"{where}: rows {k + 1}-{k + 2} (t = {t[k]:.3f}-{t[k + 1]:.3f} s): "
                              f"a jump, {v:.3g} m/s on average, above the speed limit "
                              f"{lim.speed:.3g} m/s")
    Mx, My = _clamped_second_derivatives(t, x), _clamped_second_derivatives(t, y)
    rows = []
    for k in range(n - 1):
        h = t[k + 1] - t[k]
        row = [t[k], h]
        for yy, M in ((x, Mx), (y, My)):
            c1 = (yy[k + 1] - yy[k]) / h - h * (2.0 * M[k] + M[k + 1]) / 6.0
            row += [yy[k], c1, 0.5 * M[k], (M[k + 1] - M[k]) / (6.0 * h), 0.0]
        rows.append(row)
        # limits on this piece: speed sampled, acceleration at the knots (linear), jerk const
        out = np.empty(15)
        tab = np.array([row], dtype=np.float64)
        vmax, amax = 0.0, 0.0
        for j in range(9):
            pieces_eval(t[k] + h * j / 8.0, tab, out)
            vmax = max(vmax, math.hypot(out[5], out[6]))
            amax = max(amax, math.hypot(out[10], out[11]))
        jerk = 6.0 * math.hypot(row[5], row[10])
        at = f"{where}: rows {k + 1}-{k + 2} (t = {t[k]:.3f}-{t[k + 1]:.3f} s)"
        if vmax > lim.speed * (1 + 1e-9):
            raise ConfigError(f"{at}: speed {vmax:.3g} m/s exceeds the limit {lim.speed:.3g} m/s")
        if amax > lim.acc * (1 + 1e-9):
            raise ConfigError(f"{at}: acceleration {amax:.3g} m/s^2 exceeds the limit "
                              f"{lim.acc:.3g} m/s^2")
        if jerk > lim.jerk * (1 + 1e-9):
            raise ConfigError(f"{at}: jerk {jerk:.3g} m/s^3 exceeds the limit "
                              f"{lim.jerk:.3g} m/s^3")
    rows.append(_const_velocity_row(t[-1], math.inf, (x[-1], y[-1]), (0.0, 0.0)))
    return np.ascontiguousarray(np.array(rows, dtype=np.float64))


def read_path_csv(path: str | Path, where: str = "reference.file"
                  ) -> tuple[list[str], list[list[float]]]:
    """Rows of a path CSV file with a header ``x,y`` or ``t,x,y`` (``#`` lines are comments).
    Raises :class:`ConfigError` naming the file and line of anything malformed."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"{where}: cannot read {str(path)!r}: {exc.strerror}") from None
    lines = [(i + 1, ln) for i, ln in enumerate(text.splitlines())
             if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise ConfigError(f"{where}: {path}: no header and no rows")
    header = [h.strip().lower() for h in next(csv.reader([lines[0][1]]))]
    if header not in (["x", "y"], ["t", "x", "y"]):
        raise ConfigError(f"{where}: {path}:{lines[0][0]}: header must be 'x,y' or 't,x,y', "
                          f"got {lines[0][1]!r}")
    rows = []
    for lineno, ln in lines[1:]:
        cells = next(csv.reader([ln]))
        if len(cells) != len(header):
            raise ConfigError(f"{where}: {path}:{lineno}: expected {len(header)} values, "
                              f"got {len(cells)} ({ln!r})")
        try:
            vals = [float(c) for c in cells]
        except ValueError:
            raise ConfigError(f"{where}: {path}:{lineno}: not a number in {ln!r}") from None
        if not all(math.isfinite(v) for v in vals):
            raise ConfigError(f"{where}: {path}:{lineno}: not a finite number in {ln!r}")
        rows.append(vals)
    if len(rows) < 2:
        raise ConfigError(f"{where}: {path}: needs at least 2 rows, got {len(rows)}")
    if header[0] == "t":
        for k in range(1, len(rows)):
            if not rows[k][0] > rows[k - 1][0]:
                raise ConfigError(f"{where}: {path}: row {k + 1}: t = {rows[k][0]!r} does not "
                                  f"increase (previous {rows[k - 1][0]!r})")
    return header, rows


# ---------------------------------------------------------------------------- reference
class PathReference:
    """A planar path reference: rows ``(p_r, 0, 0, 0 | p_r', 0, 0, 0 | p_r'', 0, 0, 0)``.

    ``kind_code``/``params``/``table`` are the data the law kernel evaluates
    (``REF_LEMNISCATE`` with ``params``, ``REF_PIECES`` with ``table``); the chart rows are
    not part of a planar path (the law tracks the position only). ``t_end`` is when the path
    reaches its end (``inf`` for a periodic one), ``period_s`` its period (None if not
    periodic), ``waypoints`` the points it was planned through.
    """

    n_ref = 15

    def __init__(self, kind: str, kind_code: int, params: np.ndarray, table: np.ndarray,
                 limits: ResolvedLimits, t_end: float, period_s: float | None = None,
                 waypoints: tuple[tuple[float, float], ...] = ()) -> None:
        self.kind, self.kind_code = kind, int(kind_code)
        self.params = np.ascontiguousarray(params, dtype=np.float64)
        self.table = np.ascontiguousarray(table, dtype=np.float64)
        self.limits, self.t_end, self.period_s = limits, float(t_end), period_s
        self.waypoints = waypoints

    def at(self, t: float) -> np.ndarray:
        out = np.empty(15)
        if self.kind_code == REF_LEMNISCATE:
            lemniscate_eval(float(t), self.params, out)
        else:
            pieces_eval(float(t), self.table, out)
        return out

    def sample(self, times: np.ndarray) -> np.ndarray:
        return np.array([self.at(float(t)) for t in np.asarray(times, dtype=float)])

    @property
    def start(self) -> tuple[float, float]:
        r = self.at(0.0)
        return float(r[0]), float(r[1])


def _check_sampled(ref: PathReference, t_span: float, where: str) -> None:
    """Refuse a closed-form path whose speed or acceleration exceed the limits (1 ms grid)."""
    lim = ref.limits
    for t in np.arange(0.0, t_span, 1e-3):
        r = ref.at(float(t))
        v, a = math.hypot(r[5], r[6]), math.hypot(r[10], r[11])
        if v > lim.speed * (1 + 1e-9):
            raise ConfigError(f"{where}: speed {v:.3g} m/s at t = {t:.3f} s exceeds the limit "
                              f"{lim.speed:.3g} m/s")
        if a > lim.acc * (1 + 1e-9):
            raise ConfigError(f"{where}: acceleration {a:.3g} m/s^2 at t = {t:.3f} s "
                              f"(p = ({r[0]:.3f}, {r[1]:.3f}) m) exceeds the limit "
                              f"{lim.acc:.3g} m/s^2")


def _lemniscate(cfg: Any, lim: ResolvedLimits, start: tuple[float, float]) -> PathReference:
    a, v = cfg.size, cfg.speed
    require(a > 0, "reference.size", f"must be > 0, got {a!r}")
    require(0 < v <= lim.speed, "reference.speed",
            f"{v!r} m/s must be in (0, {lim.speed:g}] m/s (the speed limit)")
    w = v / (a * math.sqrt(2.0))                     # peak speed a w sqrt(2) at the crossing
    Tr = cfg.ramp_s if cfg.ramp_s is not None else max(1.5 * v / lim.acc,
                                                       math.sqrt(6.0 * v / lim.jerk))
    require(Tr > 0, "reference.ramp_s", f"must be > 0, got {Tr!r}")
    period = 2.0 * math.pi / w
    ref = PathReference("lemniscate", REF_LEMNISCATE,
                        np.array([a, w, Tr, start[0], start[1]]), np.zeros((1, N_PIECE_COLS)),
                        lim, math.inf, period)
    _check_sampled(ref, Tr + period, "reference")
    return ref


def path_from_config(cfg: Any, model: Any, gains: Any, base_dir: Path | None = None
                     ) -> PathReference:
    """The :class:`PathReference` of a ``[reference]`` table of kind in :data:`PATH_KINDS`.

    ``model`` the controller's ``BallParams`` and ``gains`` the ball robot law's (for the
    default limits); ``base_dir`` resolves a relative ``file``. Raises :class:`ConfigError`.
    """
    lim = resolve_limits(cfg.limits, model, gains)
    start = (float(cfg.x0[0]), float(cfg.x0[1]))
    tol = cfg.corner_tolerance
    if cfg.kind == "lemniscate":
        return _lemniscate(cfg, lim, start)
    if cfg.kind == "setpoint":                        # held until setpoints arrive
        table = plan_waypoints([start, (start[0] + 1.0, start[1])], lim.speed, 0.0, lim)
        table = np.ascontiguousarray(table[-1:])
        table[0, 2:] = 0.0
        table[0, 2], table[0, 7] = start
        return PathReference("setpoint", REF_PIECES, np.zeros(5), table, lim, 0.0)
    if cfg.kind == "line":
        require(cfg.length > 0, "reference.length", f"must be > 0, got {cfg.length!r}")
        h = math.radians(cfg.heading_deg)
        end = (start[0] + cfg.length * math.cos(h), start[1] + cfg.length * math.sin(h))
        pts = [start, end]
        table = plan_waypoints(pts, cfg.speed, 0.0, lim)
        return PathReference("line", REF_PIECES, np.zeros(5), table, lim, table[-1, 0],
                             waypoints=tuple(pts))
    if cfg.kind == "waypoints":
        require(len(cfg.points) >= 1, "reference.points", "needs at least one point")
        pts = [start] + [p for p in cfg.points]
        if pts[1] == start:
            pts = pts[1:]
        table = plan_waypoints(pts, cfg.speed, tol, lim)
        return PathReference("waypoints", REF_PIECES, np.zeros(5), table, lim, table[-1, 0],
                             waypoints=tuple(pts))
    if cfg.kind == "path_file":
        require(cfg.file != "", "reference.file", "a path_file reference needs a file")
        f = Path(cfg.file)
        if not f.is_absolute() and base_dir is not None:
            f = base_dir / f
        header, rows = read_path_csv(f)
        if header == ["x", "y"]:
            pts = [start] + [(r[0], r[1]) for r in rows]
            if pts[1] == start:
                pts = pts[1:]
            table = plan_waypoints(pts, cfg.speed, tol, lim, where=f"reference.file {f}")
        else:
            t, x, y = ([r[k] for r in rows] for k in range(3))
            require(t[0] == 0.0, "reference.file", f"{f}: the first row must be at t = 0, "
                    f"got {t[0]!r}")
            gap = math.hypot(x[0] - start[0], y[0] - start[1])
            require(gap <= 1e-3, "reference.file", f"{f}: row 1 ({x[0]}, {y[0]}) is {gap:.3g} m "
                    f"from the start x0 {start} (a jump)")
            table = spline_pieces(t, x, y, lim, where=f"reference.file {f}")
            pts = tuple(zip(x, y, strict=True))
        return PathReference("path_file", REF_PIECES, np.zeros(5), table, lim, table[-1, 0],
                             waypoints=tuple(pts))
    raise ConfigError(f"reference.kind: {cfg.kind!r} is not a path kind ({PATH_KINDS})")
