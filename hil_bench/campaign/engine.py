"""Running a campaign: in-process (``workers=0``) or on Dask distributed.

Default: a ``LocalCluster`` of ``workers`` processes with one thread each (the simulations
hold the GIL); ``scheduler`` / ``scheduler_file`` connect to an existing cluster instead
(``dask scheduler`` + ``dask worker``, dask-jobqueue, the Kubernetes operator:
docs/campaigns.md). Tasks are keyed ``sim-<name>-<digest>-<mode>-<index>``; a worker that
dies has its task rerouted by the scheduler, a task that killed ``allowed-failures``
workers is recorded as a failed run with the error text. Rows go to the store in batches
as they finish (``as_completed``); Ctrl-C writes the rows already in and leaves a store
that ``--resume`` completes.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hil_bench.campaign.design import draw, run_seed
from hil_bench.campaign.run import input_column, run_index
from hil_bench.campaign.spec import CampaignSpec
from hil_bench.campaign.store import Store

__all__ = ["CampaignRun", "run_campaign", "pending_indices", "warm", "task_key"]

OnResult = Callable[[int, dict[str, Any]], None]


@dataclass
class CampaignRun:
    """What one invocation did: runs selected, stored before, new, failed so far."""

    selected: int
    stored_before: int
    new: int
    failed_new: int
    errors_new: int
    interrupted: bool
    wall_s: float
    workers: int


def pending_indices(spec: CampaignSpec, store: Store, limit: int | None = None) -> list[int]:
    """Run indices of the first ``limit`` draws (all: None) not yet in ``store``."""
    done = store.indices()
    n_laws = len(spec.campaign.laws)
    top = spec.n_runs if limit is None else min(spec.n_runs, limit * n_laws)
    return [i for i in range(top) if i not in done]


def task_key(spec: CampaignSpec, index: int) -> str:
    return f"sim-{spec.campaign.name}-{spec.digest[:8]}-{spec.campaign.mode}-{index}"


def warm(spec: CampaignSpec) -> bool:
    """Compile (or load from the cache) the numba kernels of ``spec``'s runs in this process:
    a short run of index 0."""
    import dataclasses

    short = dataclasses.replace(spec, campaign=dataclasses.replace(spec.campaign,
                                                                   duration_s=0.05))
    run_index(short, 0)
    return True


def _lost_row(spec: CampaignSpec, index: int, exc: BaseException) -> dict[str, Any]:
    """The row of a task the cluster could not finish (it killed its workers)."""
    d, law = spec.split(index)
    row: dict[str, Any] = {"index": index, "draw": d, "law": law, "mode": spec.campaign.mode,
                           "seed": run_seed(spec, d)}
    row.update({input_column(k): v for k, v in draw(spec, d).items()})
    row.update({"fault_applied": "none", "completed": False, "reason": "error",
                "duration_s": math.nan, "rms_e_tail": math.nan, "max_abs_e_tail": math.nan,
                "max_abs_tau": math.nan, "max_abs_q": math.nan, "safe_stop": False,
                "passed": False, "error": f"{type(exc).__name__}: {exc}"[-2000:],
                "wall_s": math.nan})
    return row


class _Sink:
    """Batches rows into the store and drives the progress bar."""

    def __init__(self, spec: CampaignSpec, store: Store, total: int, progress: bool,
                 on_result: OnResult | None) -> None:
        self.spec, self.store, self.on_result = spec, store, on_result
        self.buf: list[dict[str, Any]] = []
        self.new = self.failed = self.errors = 0
        self.bar = None
        if progress:
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc=f"campaign {spec.campaign.name}", unit="run")

    def add(self, row: dict[str, Any]) -> None:
        self.buf.append(row)
        self.new += 1
        self.failed += int(not row["passed"])
        self.errors += int(bool(row["error"]))
        if len(self.buf) >= self.spec.campaign.batch_size:
            self.flush()
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix(failed=self.failed, errors=self.errors, refresh=False)
        if self.on_result is not None:
            self.on_result(self.new, row)

    def flush(self) -> None:
        self.store.write_batch(self.buf)
        self.buf = []

    def close(self) -> None:
        self.flush()
        if self.bar is not None:
            self.bar.close()


def _client(workers: int, scheduler: str | None, scheduler_file: str | None) -> tuple[Any, Any]:
    from distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler), None
    if scheduler_file:
        return Client(scheduler_file=scheduler_file), None
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=":0")
    return Client(cluster), cluster


def _run_dask(client: Any, spec: CampaignSpec, todo: list[int], sink: _Sink) -> None:
    from distributed import as_completed

    client.run(warm, spec)
    keys = [task_key(spec, i) for i in todo]
    futures = client.map(run_index, [spec] * len(todo), todo, key=keys, pure=False)
    index_of = {f.key: i for f, i in zip(futures, todo, strict=True)}
    try:
        for fut in as_completed(futures):
            try:
                row = fut.result()
            except Exception as exc:  # KilledWorker and the like: recorded, not lost
                row = _lost_row(spec, index_of[fut.key], exc)
            sink.add(row)
    finally:
        client.cancel(futures)


def run_campaign(spec: CampaignSpec, out: str | Path, *, workers: int = 2,
                 scheduler: str | None = None, scheduler_file: str | None = None,
                 resume: bool = False, limit: int | None = None, progress: bool = True,
                 client: Any = None, on_result: OnResult | None = None) -> CampaignRun:
    """Run the missing runs of ``spec`` into the store ``out`` (module docstring).

    workers : 0 runs in this process; N > 0 a LocalCluster of N processes (ignored with
    ``scheduler``, ``scheduler_file`` or ``client``); limit : only the first ``limit`` draws;
    on_result : called with (runs done in this invocation, row) after each row is taken.
    """
    store = Store(out)
    store.open(spec, resume)
    before = len(store.indices())
    todo = pending_indices(spec, store, limit)
    sink = _Sink(spec, store, len(todo), progress, on_result)
    t0 = time.perf_counter()
    interrupted = False
    own = None
    n_workers = 0
    try:
        if todo and (workers > 0 or scheduler or scheduler_file or client is not None):
            if client is None:
                client, cluster = _client(workers, scheduler, scheduler_file)
                own = (client, cluster)
            n_workers = len(client.scheduler_info()["workers"])
            _run_dask(client, spec, todo, sink)
        else:
            for i in todo:
                sink.add(run_index(spec, i))
    except KeyboardInterrupt:
        interrupted = True
    finally:
        sink.close()
        if own is not None:
            own[0].close()
            if own[1] is not None:
                own[1].close()
    return CampaignRun(len(todo) + before, before, sink.new, sink.failed, sink.errors,
                       interrupted, time.perf_counter() - t0, n_workers)
