"""HIL mode: the same draws over the bus, with an injected fault (slow: lock-step runs)."""

from __future__ import annotations

import pytest

from hil_bench.campaign.run import run_index
from hil_bench.campaign.spec import load_spec

from .conftest import TINY, comparable


@pytest.mark.slow
def test_hil_rows_and_fault(tmp_path):
    text = TINY.replace("[criteria]", "[faults]\nstart_s = 0.3\nduration_s = 0.5\n\n[criteria]")
    text = text.replace('values = ["none", "drop_frames"]', 'values = ["stop_answering"]')
    p = tmp_path / "hil.toml"
    p.write_text(text)
    spec = load_spec(p).with_mode("hil")
    row = run_index(spec, 0)
    assert row["mode"] == "hil" and row["error"] == "", row["error"]
    assert row["fault_applied"] == "stop_answering"
    # the robot stopped answering: the controller must stop safely (zero torque, a reason)
    assert not row["completed"] and row["safe_stop"] and row["passed"], row
    assert comparable([run_index(spec, 0)]) == comparable([row])   # reruns bit for bit


@pytest.mark.slow
def test_an_authenticated_hil_campaign_runs_as_the_plain_one(tmp_path):
    """``auth = true``: each run under a key of its own; the outcome is the plain run's."""
    import dataclasses

    p = tmp_path / "auth.toml"
    p.write_text(TINY.replace('values = ["none", "drop_frames"]', 'values = ["none"]'))
    plain = load_spec(p).with_mode("hil")
    secured = dataclasses.replace(plain, campaign=dataclasses.replace(plain.campaign,
                                                                      auth=True))
    a, b = run_index(plain, 0), run_index(secured, 0)
    assert a["error"] == b["error"] == "", (a["error"], b["error"])
    assert a["completed"] and b["completed"]
    assert b["rms_e_tail"] == pytest.approx(a["rms_e_tail"], rel=0.05)


def test_auth_needs_the_hil_mode(tmp_path):
    from firmware_py.config.typed import ConfigError

    p = tmp_path / "auth.toml"
    p.write_text(TINY.replace("[campaign]\n", "[campaign]\nauth = true\n", 1))
    with pytest.raises(ConfigError, match="auth"):
        load_spec(p)
