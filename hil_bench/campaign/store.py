"""The results store of a campaign folder: ``DIR/campaign.json`` and ``DIR/results/*.parquet``.

One Parquet file per finished batch, written under a temporary name and moved into place
with ``os.replace`` (a Parquet file is unreadable until its footer is written, so a file
under its final name is always whole). ``campaign.json`` names the spec (its text and
digest) and the mode; a store refuses rows of another spec. Resume = read the stored
run indices, run the missing ones.
"""

from __future__ import annotations

import json
import os
import uuid
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from hil_bench.campaign.spec import CampaignSpec

__all__ = ["Store", "StoreMismatch"]


class StoreMismatch(ValueError):
    """The folder holds the results of another spec or mode."""


class Store:
    """A campaign folder (module docstring)."""

    def __init__(self, out: str | Path) -> None:
        self.out = Path(out)
        self.results = self.out / "results"

    @property
    def meta_path(self) -> Path:
        return self.out / "campaign.json"

    def meta(self) -> dict[str, Any] | None:
        return json.loads(self.meta_path.read_text()) if self.meta_path.exists() else None

    def open(self, spec: CampaignSpec, resume: bool) -> None:
        """Create the folder for ``spec``, or check that it is ``spec``'s (``resume``)."""
        meta = self.meta()
        want = {"name": spec.campaign.name, "digest": spec.digest, "mode": spec.campaign.mode,
                "n_runs": spec.n_runs, "seed": spec.campaign.seed}
        if meta is not None:
            got = {k: meta.get(k) for k in want}
            if got != want:
                raise StoreMismatch(f"{self.out} holds another campaign ({got}); this spec "
                                    f"is {want}: use another --out")
            if not resume and self.indices():
                raise StoreMismatch(f"{self.out} already holds {len(self.indices())} runs "
                                    "of this campaign: pass --resume, or use another --out")
        self.results.mkdir(parents=True, exist_ok=True)
        if meta is None:
            tmp = self.meta_path.with_suffix(".json.tmp")
            tmp.write_text(json.dumps({**want, "spec_text": spec.text,
                                       "spec_path": str(spec.path or "")}, indent=2) + "\n")
            os.replace(tmp, self.meta_path)

    def write_batch(self, rows: list[dict[str, Any]]) -> Path | None:
        """Write ``rows`` as one Parquet file, atomically; None when there are none."""
        if not rows:
            return None
        rows = sorted(rows, key=lambda r: r["index"])
        name = f"batch-{rows[0]['index']:07d}-{uuid.uuid4().hex[:8]}.parquet"
        final = self.results / name
        tmp = self.results / f".{name}.tmp"
        pq.write_table(pa.Table.from_pylist(rows), tmp)
        os.replace(tmp, final)
        return final

    def files(self) -> list[Path]:
        return sorted(self.results.glob("batch-*.parquet")) if self.results.exists() else []

    def table(self) -> pa.Table | None:
        """Every stored row (first copy of an index kept), sorted by index."""
        files = self.files()
        if not files:
            return None
        t = pa.concat_tables([pq.read_table(f) for f in files], promote_options="default")
        t = t.sort_by("index")
        idx = t.column("index").to_pylist()
        keep = [i for i, v in enumerate(idx) if i == 0 or v != idx[i - 1]]
        return t.take(keep) if len(keep) != len(idx) else t

    def rows(self) -> list[dict[str, Any]]:
        t = self.table()
        return [] if t is None else t.to_pylist()

    def indices(self) -> set[int]:
        files = self.files()
        out: set[int] = set()
        for f in files:
            out.update(pq.read_table(f, columns=["index"]).column("index").to_pylist())
        return out
