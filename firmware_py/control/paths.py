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
from pathlib import Path
from typing import Any

import numpy as np

from firmware_py.config.reference import PATH_KINDS
from firmware_py.config.typed import ConfigError, require
from firmware_py.control.path_kernels import N_PIECE_COLS, lemniscate_eval, pieces_eval
from firmware_py.control.path_plan import (
    PathLimits,
    ResolvedLimits,
    plan_waypoints,
    resolve_limits,
    robot_limits,
    spline_pieces,
)

__all__ = ["PathLimits", "PATH_KINDS", "ResolvedLimits", "robot_limits", "resolve_limits",
           "PathReference", "plan_waypoints", "spline_pieces", "read_path_csv",
           "path_from_config", "REF_CIRCLE", "REF_LEMNISCATE", "REF_PIECES"]

REF_CIRCLE, REF_LEMNISCATE, REF_PIECES = 0, 1, 2


def read_path_csv(path: str | Path, where: str = "reference.file"
                  ) -> tuple[list[str], list[list[float]]]:
    """Rows of a path CSV file with a header ``x,y`` or ``t,x,y`` (``#`` lines are comments).
    Raises :class:`ConfigError` naming the file and line of anything malformed."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{where}: cannot read {str(path)!r}: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{where}: {path}: not a text (UTF-8) CSV file: byte "
                          f"0x{exc.object[exc.start]:02X} at offset {exc.start}") from None
    if "\0" in text:
        raise ConfigError(f"{where}: {path}: not a text CSV file (it holds NUL bytes)")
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
