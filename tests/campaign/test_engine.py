"""The engines: serial and Dask give the same rows; a killed worker, an interrupted and
resumed campaign, a run that raises; a single index reruns bit for bit."""

from __future__ import annotations

import os
import signal
import time

import pytest

from hil_bench.campaign.engine import pending_indices, run_campaign
from hil_bench.campaign.run import run_index
from hil_bench.campaign.spec import load_spec
from hil_bench.campaign.store import Store, StoreMismatch

from .conftest import TINY, comparable


def _check_store(out, n):
    rows = Store(out).rows()
    assert [r["index"] for r in rows] == list(range(n))          # every index exactly once
    raw = [i for f in Store(out).files() for i in
           __import__("pyarrow.parquet").parquet.read_table(f, columns=["index"])
           .column("index").to_pylist()]
    assert sorted(raw) == list(range(n))                        # no copy in any batch
    assert not list((out / "results").glob(".*.tmp"))
    return rows


def test_serial_store_complete(tiny, serial_rows):
    assert len(serial_rows) == tiny.n_runs
    assert {r["law"] for r in serial_rows} == {"adaptive", "nonadaptive"}
    assert all(r["error"] == "" for r in serial_rows)
    assert all(r["completed"] for r in serial_rows)


def test_dask_equals_serial(tiny, client, serial_rows, tmp_path):
    res = run_campaign(tiny, tmp_path / "d", client=client, progress=False)
    assert res.new == tiny.n_runs and not res.interrupted and res.workers == 2
    rows = _check_store(tmp_path / "d", tiny.n_runs)
    assert comparable(rows) == comparable(serial_rows)


def test_killed_worker_costs_only_its_task(tiny, client, serial_rows, tmp_path):
    """SIGKILL one worker process while runs are pending: the nanny restarts it, the
    scheduler reroutes its task, the store ends complete and equal to the undisturbed one."""
    killed = []

    def kill_one(done, row):
        if not killed:
            pids = client.run(os.getpid)
            pid = sorted(pids.values())[0]
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    res = run_campaign(tiny, tmp_path / "k", client=client, progress=False,
                       on_result=kill_one)
    assert killed and res.new == tiny.n_runs
    rows = _check_store(tmp_path / "k", tiny.n_runs)
    assert comparable(rows) == comparable(serial_rows)
    # the nanny brought a worker back in place of the killed one
    deadline = time.monotonic() + 180
    while len(client.scheduler_info()["workers"]) < 2 and time.monotonic() < deadline:
        time.sleep(0.5)
    pids = client.run(os.getpid)
    assert len(pids) == 2 and killed[0] not in pids.values()


def test_interrupt_then_resume(tiny, client, serial_rows, tmp_path):
    """Ctrl-C (KeyboardInterrupt in the result loop) after 4 runs: the rows in are stored,
    the store is valid, ``resume`` runs only the missing ones and ends equal."""
    def interrupt(done, row):
        if done == 4:
            raise KeyboardInterrupt

    out = tmp_path / "i"
    res = run_campaign(tiny, out, client=client, progress=False, on_result=interrupt)
    assert res.interrupted and res.new == 4
    stored = Store(out).indices()
    assert len(stored) == 4
    with pytest.raises(StoreMismatch, match="--resume"):
        run_campaign(tiny, out, client=client, progress=False)
    missing = pending_indices(tiny, Store(out))
    assert sorted(missing) == sorted(set(range(tiny.n_runs)) - stored)
    res2 = run_campaign(tiny, out, client=client, progress=False, resume=True)
    assert res2.new == tiny.n_runs - 4 and res2.stored_before == 4
    rows = _check_store(out, tiny.n_runs)
    assert comparable(rows) == comparable(serial_rows)


def test_rerun_reproduces_stored_row_bit_for_bit(tiny, serial_rows):
    for i in (1, tiny.n_runs - 2):
        assert comparable([run_index(tiny, i)]) == comparable([serial_rows[i]])


def test_store_refuses_another_spec(tiny_path, tmp_path, serial_rows):
    spec = load_spec(tiny_path)
    out = tmp_path / "s"
    run_campaign(spec, out, workers=0, progress=False, limit=1)
    other = tmp_path / "other.toml"
    other.write_text(TINY.replace("seed = 7", "seed = 8"))
    with pytest.raises(StoreMismatch, match="another campaign"):
        run_campaign(load_spec(other), out, workers=0, progress=False, resume=True)


def test_a_run_that_raises_is_a_failed_row(tmp_path):
    """control_hz drawn off the plant rate's divisors: the scenario of most draws is
    invalid; each such run is stored with its error text, none is missing."""
    text = TINY.replace('key = "plant.params.mp"\nlow = 0.8\nhigh = 1.2',
                        'key = "sim.control_hz"\nlow = 400.0\nhigh = 600.0')
    p = tmp_path / "err.toml"
    p.write_text(text)
    spec = load_spec(p)
    run_campaign(spec, tmp_path / "e", workers=0, progress=False, limit=2)
    rows = Store(tmp_path / "e").rows()
    assert [r["index"] for r in rows] == [0, 1, 2, 3]
    bad = [r for r in rows if r["error"]]
    assert bad and all("control_hz" in r["error"] and not r["passed"] for r in bad)
