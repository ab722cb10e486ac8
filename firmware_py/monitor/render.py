"""Text of the console's panels from a :class:`~firmware_py.monitor.model.Snapshot`
(Rich renderables; no Textual here, so the panels are testable on their own)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache

import numpy as np
from rich.text import Text

from firmware_py.monitor.model import Snapshot

__all__ = ["controller_panel", "streams_table", "drives_table", "estimator_panel",
           "history_panel", "command_panel", "plot_label", "sparkline", "plots_panel",
           "STATE_STYLE"]

STATE_STYLE = {"RUNNING": "bold green", "HOLDING": "bold blue", "ARMED": "bold yellow",
               "READY": "bold cyan", "FAULT": "bold white on red", "ESTOP": "bold white on red",
               "WAITING_FOR_SENSORS": "yellow", "BOOT": "yellow"}
_STALE_S = 0.25        # a stream older than this is shown as stale


def _ms(s: float) -> str:
    return "-" if not math.isfinite(s) else f"{s * 1e3:.1f} ms"


def _age(s: float) -> str:
    if not math.isfinite(s):
        return "never"
    return f"{s * 1e3:.0f} ms" if s < 10 else f"{s:.0f} s"


def controller_panel(s: Snapshot) -> Text:
    t = Text()
    t.append("controller ", "bold")
    t.append(f" {s.state} ", STATE_STYLE.get(s.state, "bold"))
    if s.degraded:
        t.append("  DEGRADED", "bold yellow")
    t.append("\nfault  ")
    t.append(s.fault or "none", "bold red" if s.fault else "green")
    t.append(f"\nloop   period {_ms(s.period_s)}  jitter {_ms(s.period_jitter_s)}"
             f"  overruns {s.overruns}")
    if s.timing is not None:
        p50, p99, mx, jit = s.timing
        t.append(f"\ncompute p50 {p50} us  p99 {p99} us  max {mx} us  jitter max {jit} us")
    else:
        t.append("\ncompute -")
    t.append(f"\nrejected by controller {s.controller_rejected}   ")
    t.append(f"bus load {s.busload * 100:.1f} %", "bold red" if s.busload > 0.5 else "")
    t.append(f"   frames {s.frames}   t {s.now:.2f} s")
    return t


def streams_table(s: Snapshot, lines: int = 16) -> Text:
    """Fixed-width columns (a Rich Table's measuring pass costs more than the whole model)."""
    t = Text()
    t.append(f"{'stream':<18}{'rate Hz':>8}{'age':>9}{'frames':>9}{'E2E rej':>8}  last reject\n",
             "bold")
    for r in s.streams[:lines]:
        t.append(f"{r.name:<18}{r.rate_hz:>8.0f}")
        t.append(f"{_age(r.age_s):>9}", "bold red" if r.age_s > _STALE_S else "")
        t.append(f"{r.frames:>9}")
        t.append(f"{r.rejected:>8}", "bold red" if r.rejected else "")
        t.append(f"  {r.last_reject}\n")
    if s.other_ids:
        t.append(f"{'other ids':<18}{'':>8}{'':>9}{s.other_ids:>9}{'':>8}  not in the contract\n")
    return t


def drives_table(s: Snapshot) -> Text:
    if s.drives_layout == "servo":
        return _servo_table(s)
    t = Text()
    t.append(f"{'drive (' + s.drives_family + ')':<18}{'state':<22}{'torque':>8}{'current':>8}"
             f"{'bus V':>6}{'age':>8}\n", "bold")
    for d in s.drives:
        t.append(f"{d.name:<18}")
        t.append(f"{d.state:<22}", "bold white on red" if d.faulted else "")
        t.append(f"{d.torque_nm:>+8.3f}{d.current_a:>+8.2f}{d.bus_voltage_v:>6.1f}"
                 f"{_age(d.age_s):>8}\n")
        t.append(f"  errors: {d.errors or '-'}\n", "bold red" if d.errors else "")
    return t


def _servo_table(s: Snapshot) -> Text:
    """Servos (moteus): mode, motor-side torque / position / velocity, age; the fault code
    by name and the last command sent to the servo."""
    t = Text()
    t.append(f"{'drive (' + s.drives_family + ')':<18}{'mode':<22}{'torque':>8}{'pos rev':>9}"
             f"{'vel rev/s':>10}{'age':>8}\n", "bold")
    for d in s.drives:
        t.append(f"{d.name:<18}")
        t.append(f"{d.state:<22}", "bold white on red" if d.faulted else "")
        t.append(f"{d.torque_nm:>+8.3f}{d.position_rev:>+9.4f}{d.velocity_rev_s:>+10.3f}"
                 f"{_age(d.age_s):>8}\n")
        t.append(f"  fault: {d.errors or '-'}", "bold red" if d.errors else "")
        t.append(f"   command: {d.command or '-'}")
        t.append(f"\n  last fault: {d.last_fault}\n" if d.last_fault else "\n",
                 "red" if d.last_fault else "")
    return t


def estimator_panel(s: Snapshot) -> Text:
    t = Text()
    t.append("estimator ", "bold")
    t.append(s.estimator, "green" if s.estimator == "ok" else "bold yellow")
    if s.fix is not None:
        x, y, std, age = s.fix
        t.append(f"\nposition (fix) x {x:+.3f} y {y:+.3f} m  std {std * 1e3:.0f} mm"
                 f"  age {_age(age)}")
    else:
        t.append("\nposition: no fixes on the bus")
    if s.setpoint is not None:
        vx, vy, age = s.setpoint
        t.append(f"\nreference (setpoint) vx {vx:+.3f} vy {vy:+.3f} m/s  age {_age(age)}")
        if s.fix_velocity is not None:
            fx, fy = s.fix_velocity
            t.append(f"\nvelocity from fixes {fx:+.3f} {fy:+.3f} m/s  error "
                     f"{math.hypot(fx - vx, fy - vy):.3f} m/s")
    elif s.target is None:
        t.append("\nreference: no setpoints on the bus")
    if s.target is not None:
        x, y, speed, age = s.target
        t.append(f"\nreference (target) x {x:+.3f} y {y:+.3f} m  at "
                 + (f"{speed:.2f} m/s" if speed > 0 else "the speed limit")
                 + f"  age {_age(age)}")
    return t


def history_panel(s: Snapshot, lines: int = 8) -> Text:
    t = Text()
    t.append("history\n", "bold")
    for ev in list(s.history)[-lines:]:
        t.append(f"{ev.t:9.3f}  {ev.text}\n", "bold red" if ev.fault else "")
    return t


def command_panel(s: Snapshot, live: bool, source: str = "") -> Text:
    t = Text()
    if source:
        t.append(f"{source}\n", "dim")
    if live:
        t.append("space/e E-STOP", "bold white on red")
        t.append("  a arm  d disarm  c clear  r release  q quit")
    else:
        t.append("trace replay: commands off", "bold yellow")
        t.append("  q quit")
    c = s.command
    if c is not None:
        t.append(f"\nlast command {c.command}: ")
        if c.confirmed is None:
            t.append("sent, waiting for the bus", "bold yellow")
        else:
            t.append(f"confirmed {c.state} after {(c.confirmed - c.sent) * 1e3:.0f} ms",
                     "bold green")
    return t


def plot_label(name: str, series: Sequence[float], unit: str) -> str:
    if not len(series):
        return f"{name}: -"
    data = np.asarray(series, dtype=float)
    return _label(name, data, unit)


def _label(name: str, data: np.ndarray, unit: str) -> str:
    return f"{name}: {data[-1]:+.3f} {unit}  [{data.min():+.3f} .. {data.max():+.3f}]"


_BARS = "▁▂▃▄▅▆▇█"


def sparkline(series: Sequence[float], width: int) -> str:
    """``series`` as one line of ``width`` bars: column ``k`` is the mean of the samples
    ``[k n / width, (k + 1) n / width)`` (every sample in one column; with fewer samples
    than columns each sample spans several), its height ``int(7 (v - lo) / (hi - lo))``
    of eight with ``lo``, ``hi`` the range of the samples (the buckets and heights of
    Textual's ``Sparkline`` with a mean per bucket, computed in numpy)."""
    if width <= 0:
        return ""
    if not len(series):
        return "▁" * width
    return _bars(np.asarray(series, dtype=float), width)


def _bars(data: np.ndarray, width: int) -> str:
    n = len(data)
    if n >= width:
        starts, counts = _buckets(n, width)
        values = np.add.reduceat(data, starts) / counts
    else:
        values = data[_stretch(n, width)]
    lo, hi = float(data.min()), float(data.max())
    if not (math.isfinite(lo) and math.isfinite(hi)):
        finite = data[np.isfinite(data)]
        if finite.size == 0:
            return "?" * width
        lo, hi = float(finite.min()), float(finite.max())
    idx = (values - lo) * (7.0 / (hi - lo or 1.0))
    idx[~(idx >= 0.0)] = 0.0             # NaN (and below the range): the floor
    np.minimum(idx, 7.0, out=idx)
    bars = _BARS
    return "".join([bars[k] for k in idx.astype(np.int64).tolist()])


@lru_cache(maxsize=64)
def _buckets(n: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    starts = np.arange(width) * n // width
    return starts, np.diff(np.append(starts, n)).astype(float)


@lru_cache(maxsize=64)
def _stretch(n: int, width: int) -> np.ndarray:
    return np.arange(width) * n // width


def plots_panel(plots: Sequence[tuple[str, str, Sequence[float]]], width: int,
                style: str = "green") -> Text:
    """All plots as one text: per plot (name, unit, series) its label line and its
    :func:`sparkline` line of ``width`` columns (one style per line: a handful of
    segments for the whole panel, where a widget per plot with a colour per bar costs the
    terminal a style change per column)."""
    t = Text(no_wrap=True, overflow="crop")
    for name, unit, series in plots:
        if len(series):
            data = np.fromiter(series, dtype=float, count=len(series))
            t.append(_label(name, data, unit) + "\n")
            t.append(_bars(data, width) + "\n", style)
        else:
            t.append(f"{name}: -\n")
            t.append("▁" * width + "\n", style)
    t.rstrip()
    return t
