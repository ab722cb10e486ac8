"""Plot decoded signals of a trace against time (one panel per unit, shared x axis).

Uses matplotlib's object API with the Agg canvas, so it works headless and leaves
the global pyplot state alone.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from can_protocol.argtypes import check_output_file
from hil_bench.trace.decode import DecodedMessage, signal_series

__all__ = ["plot_signals"]


def plot_signals(decoded: dict[str, DecodedMessage], specs: Sequence[str],
                 out: str | os.PathLike[str], *, title: str = "",
                 relative_time: bool = True) -> Path:
    """Draw ``specs`` (``Message.Signal`` or unique ``Signal``) into a PNG/SVG/PDF.

    Signals that share a unit share a panel.  Time is shown from the first plotted
    sample when ``relative_time``.

    Raises
    ------
    KeyError
        A signal is not in the trace or is ambiguous.
    """
    if not specs:
        raise ValueError("no signals to plot")
    series = [signal_series(decoded, s) for s in specs]
    t0 = min(float(np.nanmin(t)) for _, t, _, _ in series if t.size) if relative_time else 0.0
    units: dict[str, list[tuple[str, np.ndarray, np.ndarray]]] = {}
    for label, t, v, unit in series:
        units.setdefault(unit, []).append((label, t, v))
    fig = Figure(figsize=(10, 2.4 * len(units) + 0.6), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(units), 1, sharex=True, squeeze=False)[:, 0]
    for ax, (unit, lines) in zip(axes, units.items(), strict=True):
        for label, t, v in lines:
            ax.plot(t - t0, v, label=label, linewidth=0.9)
        ax.set_ylabel(unit or "value")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize="small")
    axes[-1].set_xlabel("time [s]" + (" from first sample" if relative_time else ""))
    if title:
        fig.suptitle(title)
    path = check_output_file(out)  # a missing folder is a mistyped path, not created
    fig.savefig(path, dpi=110)
    return path
