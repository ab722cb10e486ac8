"""One run alone: its stored row again (``run_index``) and its full demo-style figures.

``hil-bench campaign --spec F --rerun I --out D`` writes ``D/row.json`` (the row as the
campaign stores it, reproduced bit for bit on the same code and machine) and the figures
of the run: for ``hil`` the demo's (path, position error, torques, pendulum and estimator),
for ``offline`` the path, the position error, the torques and the pendulum angles.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from hil_bench.campaign.report import save_figure
from hil_bench.campaign.run import run_index, simulate_index
from hil_bench.campaign.spec import CampaignSpec

__all__ = ["rerun"]


def _offline_figures(res: Any, out: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = []
    fig, ax = plt.subplots(figsize=(6, 6))
    ax.plot(res.ref[:, 0], res.ref[:, 1], "k--", label="reference")
    ax.plot(res.plant[:, 0], res.plant[:, 1], label="robot (true)")
    ax.set(xlabel="u_b [m]", ylabel="v_b [m]", title="Path on the plane", aspect="equal")
    ax.legend()
    names.append(save_figure(fig, out / "path.png"))
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(res.t, res.pos_err * 1e3)
    ax.set(xlabel="t [s]", ylabel="|e_pos| [mm]", title=f"Position error: {res.reason}")
    names.append(save_figure(fig, out / "position_error.png"))
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for j in range(2):
        axes[0].plot(res.t, res.tau[:, j], label=f"tau{j + 1}")
        axes[1].plot(res.t, np.degrees(res.plant[:, 9 + j]), label=f"q{j + 1}")
    axes[0].set(ylabel="[N m]", title="Joint torques and pendulum angles")
    axes[1].set(xlabel="t [s]", ylabel="[deg]")
    axes[0].legend()
    axes[1].legend()
    names.append(save_figure(fig, out / "torques_pendulum.png"))
    plt.close("all")
    return names


def rerun(spec: CampaignSpec, index: int, out: str | Path) -> dict[str, Any]:
    """Rerun ``index`` of ``spec`` alone into ``out``; return its row."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    row = run_index(spec, index)
    _, res, _ = simulate_index(spec, index)
    if spec.campaign.mode == "hil":
        from hil_bench.hil.demo import _figures as hil_figures

        figures = hil_figures(res, None, out)
    else:
        figures = _offline_figures(res, out)
    row["figures"] = figures
    (out / "row.json").write_text(json.dumps(row, indent=2, default=str) + "\n")
    return row
