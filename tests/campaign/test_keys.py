"""Campaign input keys: the grammar and setting a value in a scenario mapping."""

from __future__ import annotations

import tomllib

import pytest

from firmware_py.config.typed import ConfigError
from hil_bench.campaign.keys import check_key, is_plain_key, set_key
from hil_bench.scenario import scenario_path


@pytest.mark.parametrize("key, plain", [("plant.params.mp", True), ("initial.q[0]", True),
                                        ("mp", False), ("plant.params.mp[x]", False),
                                        ("fault", False), ("1plant.mp", False)])
def test_the_key_grammar(key: str, plain: bool) -> None:
    assert is_plain_key(key) is plain


def test_set_key_sets_a_value_and_one_element_of_a_list() -> None:
    raw = {"plant": {"params": {"mp": 1}}, "initial": {"q": [0.0, 0.0]}}
    set_key(raw, "plant.params.mp", 2)
    set_key(raw, "initial.q[1]", 0.25)
    set_key(raw, "plant.effects.friction_mu", 0.8)
    assert raw == {"plant": {"params": {"mp": 2.0}, "effects": {"friction_mu": 0.8}},
                   "initial": {"q": [0.0, 0.25]}}
    assert isinstance(raw["plant"]["params"]["mp"], float)


def test_check_key_judges_the_scenario_it_would_make_and_leaves_the_base_alone() -> None:
    raw = tomllib.loads(scenario_path("ball_robot").read_text())
    before = repr(raw)
    check_key(raw, "plant.params.mp", 1.1)
    with pytest.raises(ConfigError, match="no element 9"):
        check_key(raw, "initial.q[9]", 0.1)
    with pytest.raises(ConfigError):
        check_key(raw, "plant.params.mp", -1.0)
    with pytest.raises(ConfigError, match="not a table"):
        check_key(raw, "scenario.name.x", 1.0)
    assert repr(raw) == before
