"""A scenario file's edges refused at load with the file, the key and the reason: a
reference file that is not text, a torque limit the bus cannot carry, a ``[drives]``
table its family cannot run, and ``--set`` overrides, which pass the file's checks."""

from __future__ import annotations

import math
import random
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from can_protocol.codecs import signal_range
from can_protocol.ids import Function
from firmware_py.config.overrides import override_mapping, parse_override
from firmware_py.config.typed import ConfigError
from firmware_py.control.registry import load_controller_config
from hil_bench.scenario import load_scenario, scenario_path

DEMO = scenario_path("hil_demo")
LOADERS = {"controller": load_controller_config, "bench": load_scenario}


def variant(tmp_path: Path, name: str, *, replace: tuple[str, str] | None = None,
            append: str = "") -> Path:
    """The demo scenario with one text replaced and/or tables appended, as ``name``."""
    text = DEMO.read_text()
    if replace is not None:
        assert replace[0] in text
        text = text.replace(replace[0], replace[1], 1)
    path = tmp_path / name
    path.write_text(text + append)
    return path


@pytest.mark.parametrize("loader", sorted(LOADERS))
@pytest.mark.parametrize("content", [bytes(random.Random(7).randrange(256) for _ in range(512)),
                                     b"x,y\n0,0\n\x00\x00\n1,1\n"], ids=["random", "nul"])
def test_a_binary_reference_file_names_the_file_and_the_key(tmp_path: Path, loader: str,
                                                            content: bytes) -> None:
    (tmp_path / "path.csv").write_bytes(content)
    path = variant(tmp_path, "ref.toml",
                   replace=('kind = "rolling"', 'kind = "path_file"\nfile = "path.csv"'))
    with pytest.raises(ConfigError) as err:
        LOADERS[loader](path)
    msg = str(err.value)
    assert msg.startswith(f"{path}: reference.file: ") and "path.csv" in msg
    assert "not a text" in msg


@pytest.mark.parametrize("loader", sorted(LOADERS))
def test_a_torque_limit_the_dbc_cannot_carry_is_refused_at_load(tmp_path: Path,
                                                                loader: str) -> None:
    low, high = signal_range(Function.TORQUE_CMD, "Torque")
    assert (low, high) == (-30, 30)                  # sphere.dbc's TorqueCmd Torque
    path = variant(tmp_path, "tl.toml", replace=("torque_limit_nm = 2.5",
                                                 "torque_limit_nm = 1e9"))
    with pytest.raises(ConfigError, match=r"tl.toml: runtime.torque_limit_nm: 1000000000.0 N m "
                                          r"is more than the bus carries: .*-30..30 N m"):
        LOADERS[loader](path)
    just = variant(tmp_path, "ok.toml", replace=("torque_limit_nm = 2.5",
                                                 f"torque_limit_nm = {float(high)}"))
    assert LOADERS[loader](just).runtime.torque_limit_nm == high
    over = variant(tmp_path, "over.toml", replace=("torque_limit_nm = 2.5",
                                                   f"torque_limit_nm = {high + 0.001}"))
    with pytest.raises(ConfigError, match="runtime.torque_limit_nm"):
        LOADERS[loader](over)


@pytest.mark.parametrize("loader", sorted(LOADERS))
@pytest.mark.parametrize("table,key,reason", [
    ('[drives]\nkind = "odrive"\n', "drives.joints", "two joints, got 0"),
    ('[drives]\nkind = "moteus"\n[[drives.joints]]\nnode = 1\n', "drives.joints",
     "two joints, got 1"),
    ('[drives]\nkind = "canopen"\n', "drives.kind", "'canopen' is not one of"),
    # ODrive node 4 holds ids 0x080..0x09F, among them frames of the sphere contract
    ('[drives]\nkind = "odrive"\n[[drives.joints]]\nnode = 4\n[[drives.joints]]\nnode = 3\n',
     "drives.joints", "ODrive node 4 uses ids"),
], ids=["odrive-no-joints", "moteus-one-joint", "unknown-kind", "odrive-id-overlap"])
def test_drives_errors_name_the_file_and_the_key(tmp_path: Path, loader: str, table: str,
                                                 key: str, reason: str) -> None:
    path = variant(tmp_path, "drives.toml", append="\n" + table)
    with pytest.raises(ConfigError) as err:
        LOADERS[loader](path)
    msg = str(err.value)
    assert msg.startswith(f"{path}: {key}: ") and reason in msg, msg


def test_the_shipped_drive_scenarios_still_load() -> None:
    for name in ("hil_demo_odrive", "hil_demo_moteus"):
        assert load_controller_config(scenario_path(name)).drives.kind in ("odrive", "moteus")
        assert load_scenario(scenario_path(name)).drives is not None


# --- --set overrides: the file's checks ------------------------------------------------

@pytest.mark.parametrize("override,message", [
    ("law.gains.kp=fast", "law.gains.kp: expected a number, got 'fast'"),
    ("law.gains.kp=inf", "law.gains.kp: expected a finite number, got inf"),
    ("law.gains.kp=nan", "law.gains.kp: expected a finite number, got nan"),
    ("runtime.torque_limit_nm=inf", "runtime.torque_limit_nm: expected a finite number"),
    ("runtime.torque_limit_nm=100", "runtime.torque_limit_nm: 100.0 N m is more than"),
    ("runtime.rate_hz=-5", "runtime.rate_hz: must be in (0, 10000]"),
    ("law.gains.kx=1", "law.gains.kx: unknown key"),
    ("law.kind.x=1", "law.kind.x: cannot set it, law.kind is a value"),
    ("drives.kind=canopen", "drives.kind: 'canopen' is not one of"),
    ("law.gains.kp", "is not KEY=VALUE"),
])
def test_an_override_passes_the_checks_of_the_file(override: str, message: str) -> None:
    with pytest.raises(ConfigError) as err:
        load_controller_config(DEMO, [override])
    msg = str(err.value)
    assert msg.startswith(f"{DEMO} (with --set {override}): ") and message in msg, msg


def test_the_same_value_in_the_file_and_in_an_override_meets_the_same_check(
        tmp_path: Path) -> None:
    in_file = variant(tmp_path, "kp.toml", replace=("kp = 1.0", "kp = inf"))
    with pytest.raises(ConfigError) as from_file:
        load_controller_config(in_file)
    with pytest.raises(ConfigError) as from_set:
        load_controller_config(DEMO, ["law.gains.kp=inf"])
    assert str(from_file.value).split(": ", 1)[1] == str(from_set.value).split("): ", 1)[1]


def test_good_overrides_change_the_field_and_add_a_missing_table() -> None:
    cfg = load_controller_config(DEMO, ["law.gains.kp=2", "runtime.torque_limit_nm=30",
                                        "law.limits.tau_rate_max=5e2"])
    assert cfg.law.gains.kp == 2.0 and isinstance(cfg.law.gains.kp, float)
    assert cfg.runtime.torque_limit_nm == 30.0 and cfg.law.limits.tau_rate_max == 500.0
    raw = override_mapping({"scenario": {"name": "x"}}, ["localizer.rate_hz=5"])
    assert raw == {"scenario": {"name": "x"}, "localizer": {"rate_hz": 5}}
    assert parse_override("law.kind=ball_robot") == ("law.kind", "ball_robot")


@settings(max_examples=40, deadline=None)
@given(text=st.one_of(st.text(min_size=1, max_size=12),
                      st.floats(allow_nan=True, allow_infinity=True).map(repr),
                      st.integers(-10**30, 10**30).map(str)))
def test_any_override_of_a_gain_is_a_valid_config_or_a_config_error(text: str) -> None:
    """Whatever follows ``law.gains.kp=``: a finite number in the gain's range is taken,
    everything else is a ConfigError naming the key (never another exception)."""
    try:
        cfg = load_controller_config(DEMO, [f"law.gains.kp={text}"])
    except ConfigError as exc:
        assert "law.gains.kp" in str(exc)
        return
    assert math.isfinite(cfg.law.gains.kp)
