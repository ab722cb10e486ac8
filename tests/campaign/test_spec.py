"""Campaign specs: the shipped ones load, bad ones fail with the key named."""

from __future__ import annotations

import pytest

from firmware_py.config.typed import ConfigError
from hil_bench.campaign.spec import load_spec, spec_path

from .conftest import TINY


@pytest.mark.parametrize("name", ["quick", "robot", "wide"])
def test_shipped_specs_load(name):
    spec = load_spec(name)
    assert spec.campaign.name == name
    assert spec.n_runs == spec.campaign.draws * len(spec.campaign.laws)
    assert spec_path(f"campaigns/{name}.toml").resolve() == spec_path(name).resolve()


def test_robot_spec_ranges():
    """+-20 % on masses, length and pendulum inertia, +-5 % radius, about the design."""
    spec = load_spec("robot")
    by = {i.key: i for i in spec.inputs}
    for key, design, rel in (("plant.params.m", 0.5, 0.2), ("plant.params.mp", 1.0, 0.2),
                             ("plant.params.l", 0.15, 0.2), ("plant.params.Jpc", 0.02, 0.2),
                             ("plant.params.R", 0.2, 0.05)):
        assert by[key].low == pytest.approx(design * (1 - rel))
        assert by[key].high == pytest.approx(design * (1 + rel))
    assert "stop_answering" in by["fault"].values


def _bad(tmp_path, old, new):
    p = tmp_path / "bad.toml"
    text = TINY.replace(old, new)
    assert text != TINY
    p.write_text(text)
    with pytest.raises(ConfigError) as exc:
        load_spec(p)
    return str(exc.value)


@pytest.mark.parametrize("old,new,where", [
    ('key = "plant.params.mp"', 'key = "plant.params.mpp"', "inputs[0].key"),
    ('key = "plant.params.mp"', 'key = "plantparams"', "inputs[0].key"),
    ("low = 0.8", "low = 1.5", "inputs[0].high"),
    ('design = "lhs"', 'design = "grid"', "campaign.design"),
    ('design = "lhs"', 'design = "sobol"', "campaign.draws"),
    ("draws = 6", "draws = 0", "campaign.draws"),
    ('values = ["none", "drop_frames"]', 'values = ["none", "explode"]', "inputs[2].values"),
    ('laws = ["adaptive", "nonadaptive"]', 'laws = ["adaptive", "adaptive"]', "campaign.laws"),
    ('laws = ["adaptive", "nonadaptive"]', 'laws = ["adaptive", "pid"]', "campaign.laws"),
    ('base = "hil_demo"\ndraws = 6\nlaws = ["adaptive", "nonadaptive"]',
     'base = "hoop_robot"\ndraws = 6\nlaws = ["adaptive", "integral"]', "campaign.laws"),
    ('base = "hil_demo"\ndraws = 6\nlaws = ["adaptive", "nonadaptive"]',
     'base = "hoop_robot"\ndraws = 6\nlaws = ["adaptive_integral"]', "campaign.laws"),
    ("[criteria]", "[criterion]", "criterion"),
    ('base = "hil_demo"', 'base = "no_such_scenario"', "campaign.base"),
])
def test_bad_spec_names_the_key(tmp_path, old, new, where):
    msg = _bad(tmp_path, old, new)
    assert "bad.toml" in msg and where in msg, msg


def test_integral_variants_are_law_variants(tmp_path):
    from hil_bench.campaign.apply import scenario_for
    from hil_bench.campaign.design import draw
    from hil_bench.campaign.run import _with_law

    p = tmp_path / "four.toml"
    p.write_text(TINY.replace('laws = ["adaptive", "nonadaptive"]',
                              'laws = ["adaptive", "nonadaptive", "integral", '
                              '"adaptive_integral"]'))
    spec = load_spec(p)
    assert spec.n_runs == 4 * spec.campaign.draws
    assert [spec.split(i) for i in range(4, 8)] == [(1, "adaptive"), (1, "nonadaptive"),
                                                    (1, "integral"), (1, "adaptive_integral")]
    base = scenario_for(spec, draw(spec, 1), "offline")
    flags = {law: (_with_law(base, law).law.adaptive, _with_law(base, law).law.integral)
             for law in spec.campaign.laws}
    assert flags == {"adaptive": (True, False), "nonadaptive": (False, False),
                     "integral": (False, True), "adaptive_integral": (True, True)}
    assert load_spec("wide").campaign.laws == ("adaptive", "nonadaptive", "integral",
                                               "adaptive_integral",
                                               "adaptive_integral_learnt")
    assert load_spec("robot").campaign.laws == ("adaptive", "nonadaptive")


def test_missing_file():
    with pytest.raises(ConfigError, match="no such config file"):
        load_spec("/nonexistent/spec.toml")


def test_without_keeps_the_draws(tiny):
    from hil_bench.campaign.apply import faults_for
    from hil_bench.campaign.design import draw

    off = tiny.with_mode("hil").without("fault")
    assert off.digest != tiny.with_mode("hil").digest
    assert [draw(off, d) for d in range(6)] == [draw(tiny, d) for d in range(6)]
    assert all(faults_for(off, draw(off, d), 0) is None for d in range(6))
    assert any(faults_for(tiny, draw(tiny, d), 0) is not None for d in range(6))
    with pytest.raises(ConfigError, match="no such input"):
        tiny.without("nope")


@pytest.mark.parametrize("faults,where,reason", [
    ("start_s = -5", "faults.start_s", "must be >= 0, got -5.0"),
    ("duration_s = -1", "faults.duration_s", "must be > 0, got -1.0"),
    ("duration_s = 0", "faults.duration_s", "must be > 0, got 0.0"),
    ("fraction = 7", "faults.fraction", "must be in [0, 1], got 7.0"),
    ("delay_s = -0.5", "faults.delay_s", "must be >= 0, got -0.5"),
    ('target = "gps"', "faults.target", "'gps' is not one of"),
])
def test_a_fault_window_outside_the_events_ranges_is_refused_at_load(tmp_path, faults, where,
                                                                     reason):
    """The checks of the injected event (hil_bench.emulator.config.FaultEvent) at load, not
    in the first run that injects one."""
    p = tmp_path / "bad.toml"
    p.write_text(f"{TINY}\n[faults]\n{faults}\n")
    with pytest.raises(ConfigError) as exc:
        load_spec(p)
    msg = str(exc.value)
    assert msg.startswith(f"{p}: {where}: ") and reason in msg, msg


def test_the_learnt_variant_enables_the_learnt_frequency_for_itself_only(tmp_path):
    from firmware_py.control.ball_robot import LEARNT_FREQUENCY
    from hil_bench.campaign.apply import scenario_for
    from hil_bench.campaign.design import draw
    from hil_bench.campaign.run import _with_law

    p = tmp_path / "two.toml"
    p.write_text(TINY.replace('laws = ["adaptive", "nonadaptive"]',
                              'laws = ["adaptive_integral", "adaptive_integral_learnt"]'))
    spec = load_spec(p)
    base = scenario_for(spec, draw(spec, 0), "offline")
    plain, learnt = (_with_law(base, law).law for law in spec.campaign.laws)
    assert (plain.adaptive, plain.integral, plain.frequency.enabled) == (True, True, False)
    assert (learnt.adaptive, learnt.integral) == (True, True)
    assert learnt.frequency == LEARNT_FREQUENCY
    # the same draws as with any other list of variants: the design does not depend on it
    q = tmp_path / "one.toml"
    q.write_text(TINY)
    assert draw(spec, 3) == draw(load_spec(q), 3)
