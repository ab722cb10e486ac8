"""Campaign test fixtures: a tiny spec (1 s runs) and one 2-worker LocalCluster per session."""

from __future__ import annotations

import pytest

TINY = """
[campaign]
name = "tiny"
base = "hil_demo"
draws = 6
laws = ["adaptive", "nonadaptive"]
design = "lhs"
seed = 7
mode = "offline"
duration_s = 1.0
batch_size = 3

[criteria]
rms_e_tail_max = 0.03

[[inputs]]
key = "plant.params.mp"
low = 0.8
high = 1.2

[[inputs]]
key = "floor.slope_deg"
dist = "normal"
mean = 1.0
std = 1.0
low = 0.0
high = 3.0

[[inputs]]
key = "fault"
dist = "categorical"
values = ["none", "drop_frames"]
modes = ["hil"]
"""


def comparable(rows: list[dict]) -> list[dict]:
    """Rows without the wall time (the one column that is not a function of the index)."""
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


@pytest.fixture
def tiny_path(tmp_path):
    p = tmp_path / "tiny.toml"
    p.write_text(TINY)
    return p


@pytest.fixture
def tiny(tiny_path):
    from hil_bench.campaign.spec import load_spec

    return load_spec(tiny_path)


@pytest.fixture(scope="session")
def serial_rows(tmp_path_factory):
    """The tiny campaign run in this process: the undisturbed reference."""
    from hil_bench.campaign.engine import run_campaign
    from hil_bench.campaign.spec import load_spec
    from hil_bench.campaign.store import Store

    d = tmp_path_factory.mktemp("serial")
    (d / "tiny.toml").write_text(TINY)
    spec = load_spec(d / "tiny.toml")
    run_campaign(spec, d / "out", workers=0, progress=False)
    return Store(d / "out").rows()


@pytest.fixture(scope="session")
def client():
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=":0")
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()
