"""Scenario files and the configuration composites: every bundled file loads, bad input is
reported with the table.key and the value."""

from __future__ import annotations

from pathlib import Path

import pytest

from firmware_py.config.controller import ControllerConfig
from firmware_py.config.typed import ConfigError
from firmware_py.control.registry import load_controller_config
from hil_bench.scenario import Scenario, load_scenario, scenario_path

SCEN = Path(__file__).parents[2] / "hil_bench" / "scenarios"
MINE = ["hoop", "hoop_sampled", "hoop_robot", "ball_paper", "ball_sampled"]


@pytest.mark.parametrize("name", MINE)
def test_bundled_scenarios_load(name: str) -> None:
    sc = load_scenario(SCEN / f"{name}.toml")
    assert isinstance(sc, Scenario) and sc.scenario.name == name
    cfg = load_controller_config(SCEN / f"{name}.toml")
    assert isinstance(cfg, ControllerConfig) and cfg.law == sc.law and cfg.model == sc.model


def test_paper_hoop_values() -> None:
    sc = load_scenario(SCEN / "hoop.toml")
    assert (sc.model.m, sc.model.mp, sc.model.R, sc.model.l) == (0.5, 1.0, 0.2, 0.15)
    assert (sc.plant.params.m, sc.plant.params.R, sc.plant.params.g) == (0.55, 0.22, 9.85)
    assert sc.model.Jp > sc.model.mp * sc.model.R * sc.model.l  # H bounded away from zero
    assert sc.plant.params.Jp > sc.plant.params.mp * sc.plant.params.R * sc.plant.params.l
    assert sc.sim.mode == "continuous" and sc.scenario.duration_s == 20.0


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


def _edit(name: str, old: str, new: str) -> str:
    text = (SCEN / f"{name}.toml").read_text()
    assert old in text
    return text.replace(old, new, 1)


def test_bad_gain_value_is_named(tmp_path: Path) -> None:
    p = _write(tmp_path, _edit("hoop", "k = 18.0", 'k = "fast"'))
    with pytest.raises(ConfigError, match=r"law\.gains\.k: expected a number, got 'fast'"):
        load_scenario(p)
    with pytest.raises(ConfigError, match=r"law\.gains\.k: expected a number, got 'fast'"):
        load_controller_config(p)


def test_out_of_range_value_is_named(tmp_path: Path) -> None:
    p = _write(tmp_path, _edit("hoop", "kw = 35.0", "kw = -1.0"))
    with pytest.raises(ConfigError, match=r"law\.gains\.kw: must be > 0, got -1\.0"):
        load_scenario(p)
    p = _write(tmp_path, _edit("hoop", "R = 0.22", "R = 0.1"))
    with pytest.raises(ConfigError, match=r"plant\.params\.l: pendulum must fit"):
        load_scenario(p)


def test_unknown_key_and_table_are_named(tmp_path: Path) -> None:
    p = _write(tmp_path, _edit("ball_paper", "[law.gains]", "[law.gains]\nKk = 1.0"))
    with pytest.raises(ConfigError, match=r"law\.gains\.Kk: unknown key"):
        load_scenario(p)
    p = _write(tmp_path, (SCEN / "hoop.toml").read_text() + "\n[bogus]\nx = 1\n")
    with pytest.raises(ConfigError, match=r"bogus: unknown table"):
        load_scenario(p)
    with pytest.raises(ConfigError, match=r"bogus: unknown table"):
        load_controller_config(p)


def test_law_kind_must_exist_and_match_the_system(tmp_path: Path) -> None:
    p = _write(tmp_path, _edit("hoop", 'kind = "hoop_paper"', 'kind = "ball_paper"'))
    with pytest.raises(ConfigError, match=r"law\.kind: 'ball_paper' is a ball law"):
        load_scenario(p)
    p = _write(tmp_path, _edit("hoop", 'kind = "hoop_paper"', 'kind = "pid"'))
    with pytest.raises(ConfigError, match=r"law\.kind: 'pid' is not one of"):
        load_scenario(p)


def test_wrong_vector_length_is_named(tmp_path: Path) -> None:
    p = _write(tmp_path, _edit("ball_paper", "Kw = [6.0, 5.0, 1.0]", "Kw = [6.0, 5.0]"))
    with pytest.raises(ConfigError, match=r"law\.gains\.Kw: expected 3 values, got 2"):
        load_scenario(p)
    p = _write(tmp_path, _edit("hoop", "error = [0.0]", "error = [0.0, 1.0]"))
    with pytest.raises(ConfigError, match=r"initial\.error: expected 1 values"):
        load_scenario(p)


def test_sim_rates_must_nest(tmp_path: Path) -> None:
    p = _write(tmp_path, _edit("hoop_sampled", "plant_hz = 2000.0", "plant_hz = 1700.0"))
    with pytest.raises(ConfigError, match=r"sim\.plant_hz: must be a whole multiple"):
        load_scenario(p)


def test_missing_table_and_file(tmp_path: Path) -> None:
    text = (SCEN / "hoop.toml").read_text().replace("[reference]", "[unused_ref]")
    with pytest.raises(ConfigError, match=r"unused_ref: unknown table"):
        load_scenario(_write(tmp_path, text))
    with pytest.raises(ConfigError, match="no such config file"):
        load_scenario(tmp_path / "absent.toml")


def test_localizer_tables_are_validated(tmp_path: Path) -> None:
    text = scenario_path("hil_localizer").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("rate_hz = 50.0\nlatency_s", "rate_hz = 0.0\nlatency_s"))
    with pytest.raises(ConfigError, match="localizer_sim.rate_hz"):
        load_scenario(bad)
    bad.write_text(text.replace("degraded_after_s = 0.5", "degraded_after_s = -1.0"))
    with pytest.raises(ConfigError, match="localizer.degraded_after_s"):
        load_scenario(bad)
    sc = load_scenario(scenario_path("hil_localizer"))
    assert sc.controller.localizer is not None and sc.localizer_sim.latency_s == 0.04
