"""HIL against offline on the same draws of one spec: pass rates side by side (JSON).

Reads two campaign folders of the same spec (one run ``--mode offline``, one ``--mode hil``
with ``--limit K``), keeps the run indices present in both, and prints per law the pass
rate of each mode with its Clopper-Pearson interval, the pairs that differ, and the HIL
runs split by injected fault (none / a fault).

Run: ``python docs/figures/campaign_hil_vs_offline.py OFFLINE_DIR HIL_DIR``.
"""

from __future__ import annotations

import json
import sys

from hil_bench.campaign import stats
from hil_bench.campaign.store import Store


def main(offline_dir: str, hil_dir: str) -> None:
    off = {r["index"]: r for r in Store(offline_dir).rows()}
    hil = {r["index"]: r for r in Store(hil_dir).rows()}
    common = sorted(set(off) & set(hil))
    out = {"runs_in_both": len(common), "laws": {}}
    for law in sorted({hil[i]["law"] for i in common}):
        idx = [i for i in common if hil[i]["law"] == law]
        clean = [i for i in idx if hil[i]["fault_applied"] == "none"]
        out["laws"][law] = {
            "offline": stats.pass_rate(off[i] for i in idx),
            "hil": stats.pass_rate(hil[i] for i in idx),
            "hil_no_fault": stats.pass_rate(hil[i] for i in clean),
            "offline_same_draws_as_hil_no_fault": stats.pass_rate(off[i] for i in clean),
            "hil_faulted": stats.pass_rate(hil[i] for i in idx if i not in clean),
            "hil_safe_stops": sum(bool(hil[i]["safe_stop"]) for i in idx),
            "differ": [{"index": i, "fault": hil[i]["fault_applied"],
                        "offline_rms_mm": round(1e3 * off[i]["rms_e_tail"], 2),
                        "hil_rms_mm": round(1e3 * hil[i]["rms_e_tail"], 2),
                        "hil_reason": hil[i]["reason"], "offline": off[i]["passed"],
                        "hil": hil[i]["passed"]}
                       for i in idx if off[i]["passed"] != hil[i]["passed"]],
            "rms_ratio_hil_over_offline_no_fault": sorted(
                round(hil[i]["rms_e_tail"] / off[i]["rms_e_tail"], 3) for i in clean
                if hil[i]["completed"] and off[i]["rms_e_tail"] > 0),
        }
    print(json.dumps(out, indent=2, default=str))


if __name__ == "__main__":
    main(*sys.argv[1:3])
