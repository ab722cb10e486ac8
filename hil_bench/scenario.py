"""A scenario file, all of its tables: ``load_scenario(path) -> Scenario``.

The controller's view of the same file is :attr:`Scenario.controller`
(:class:`firmware_py.config.controller.ControllerConfig`). Tables and keys are listed in
docs/api-control.md §3; every error names the bad ``table.key`` and its value.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from can_protocol import families
from can_protocol.ids import BusConfig
from firmware_py.config.auth import AuthConfig
from firmware_py.config.controller import (
    SPECIAL,
    ControllerConfig,
    LawConfig,
    ReferenceConfig,
    ScenarioInfo,
    build_composite,
    check_loaded,
    params_class,
)
from firmware_py.config.drives import DrivesConfig
from firmware_py.config.localizer import LocalizerParams
from firmware_py.config.runtime import RuntimeConfig
from firmware_py.config.sensors import EncoderSpec, EstimatorParams, ImuSpec
from firmware_py.config.typed import ConfigError, build, load_toml, require
from firmware_py.control.registry import check_config
from firmware_py.model.params import BallParams, HoopParams
from hil_bench.emulator.config import FaultsConfig, MotorsConfig
from hil_bench.emulator.localizer import LocalizerSimConfig
from hil_bench.plant.effects import PlantEffects

__all__ = ["PlantConfig", "InitialConfig", "SimConfig", "Scenario", "load_scenario",
           "scenario_from_mapping", "scenario_path", "SCENARIO_DIR"]

SCENARIO_DIR = Path(__file__).parent / "scenarios"


@dataclass(frozen=True)
class PlantConfig:
    """``[plant]``: the true robot. ``[plant.params]`` HoopParams/BallParams keys,
    ``[plant.effects]`` disturbance and unmodelled effects (hil_bench.plant.effects)."""

    params: HoopParams | BallParams
    effects: PlantEffects = field(default_factory=PlantEffects)


@dataclass(frozen=True)
class InitialConfig:
    """``[initial]``: initial output error ``e(0) = x_r(0) - x(0)`` (hoop 1 value, ball 5),
    shell/hoop velocity ("rest" or "desired": ``e_w(0) = 0``), pendulum angles and rates."""

    error: tuple[float, ...] = ()
    velocity: Literal["rest", "desired"] = "rest"
    q: tuple[float, ...] = ()
    dq: tuple[float, ...] = ()


@dataclass(frozen=True)
class SimConfig:
    """``[sim]`` (offline simulation only).

    mode : "sampled" (law at control_hz, zero-order hold, RK4 plant at plant_hz) or
    "continuous" (law at every RK4 stage at continuous_hz); record_hz : stored samples;
    guard_* : a run is stopped (completed = false) when |e| [m or rad], a rate [rad/s] or
    |tau| [N m] exceeds these, before any non-finite value appears.
    """

    mode: Literal["sampled", "continuous"] = "sampled"
    control_hz: float = 500.0
    plant_hz: float = 2000.0
    continuous_hz: float = 10000.0
    record_hz: float = 100.0
    guard_e_max: float = 10.0
    guard_rate_max: float = 500.0
    guard_tau_max: float = 1e5

    def __post_init__(self) -> None:
        for name in ("control_hz", "plant_hz", "continuous_hz", "record_hz", "guard_e_max",
                     "guard_rate_max", "guard_tau_max"):
            value = getattr(self, name)
            require(value > 0, name, f"must be > 0, got {value!r}")
        ratio = self.plant_hz / self.control_hz
        require(abs(ratio - round(ratio)) < 1e-9 and round(ratio) >= 1, "plant_hz",
                f"must be a whole multiple of control_hz ({self.control_hz!r}), "
                f"got {self.plant_hz!r}")


@dataclass(frozen=True)
class Scenario:
    """All tables of one scenario file. Other areas add ONE optional field for their table.

    A drive family's emulator table (``[<family>_emulator]``, the emulated drives' own
    settings) is not a field: :attr:`drive_tables` holds each such table the file has, by
    name, typed by the family's emulated drives (``EmulatedDrives.config_type``, found
    through the registry, can_protocol.families), and ``scenario.<family>_emulator``
    reads it (None when the file has none). A new family adds nothing here.
    """

    scenario: ScenarioInfo
    model: HoopParams | BallParams
    plant: PlantConfig
    reference: ReferenceConfig
    law: LawConfig
    initial: InitialConfig = field(default_factory=InitialConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    runtime: RuntimeConfig | None = None
    motors: MotorsConfig | None = None
    faults: FaultsConfig | None = None
    imu: ImuSpec | None = None
    encoders: EncoderSpec | None = None
    estimator: EstimatorParams | None = None
    bus: BusConfig | None = None
    drives: DrivesConfig | None = None
    localizer: LocalizerParams | None = None
    localizer_sim: LocalizerSimConfig | None = None
    auth: AuthConfig | None = None
    drive_tables: Mapping[str, Any] = field(default_factory=dict)

    def __getattr__(self, name: str) -> Any:
        # only for names no field has: a registered family's emulator table
        if name.endswith(EMULATOR_TABLE) and name[:-len(EMULATOR_TABLE)] in families.names():
            try:
                tables = object.__getattribute__(self, "drive_tables")
            except AttributeError:      # not built yet (copying, unpickling)
                raise AttributeError(name) from None
            return tables.get(name)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def with_drive_table(self, name: str, table: Any) -> Scenario:
        """This scenario with the emulator table ``name`` set to ``table``."""
        return dataclasses.replace(self, drive_tables={**self.drive_tables, name: table})

    @property
    def controller(self) -> ControllerConfig:
        """The controller's view of this scenario (the fields both composites share)."""
        names = {f.name for f in dataclasses.fields(ControllerConfig)}
        return ControllerConfig(**{n: getattr(self, n) for n in names if hasattr(self, n)})

    @property
    def system(self) -> str:
        return self.scenario.system


def _build_plant(data: Any, where: str, system: str) -> PlantConfig:
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: expected a table, got {data!r}")
    for key in data:
        if key not in ("params", "effects"):
            raise ConfigError(f"{where}.{key}: unknown key (expected one of: params, effects)")
    if "params" not in data:
        raise ConfigError(f"{where}.params: missing required table")
    params = build(params_class(system), data["params"], f"{where}.params")
    effects = build(PlantEffects, data.get("effects", {}), f"{where}.effects")
    return PlantConfig(params=params, effects=effects)


def _build_initial(data: Any, where: str, system: str) -> InitialConfig:
    init = build(InitialConfig, data, where)
    n_e, n_q = (1, 1) if system == "hoop" else (5, 2)
    for name, n in (("error", n_e), ("q", n_q), ("dq", n_q)):
        value = getattr(init, name)
        require(len(value) in (0, n), f"{where}.{name}",
                f"expected {n} values for the {system}, got {list(value)!r}")
    return init


#: the name of a drive family's emulator table after the family's: ``[odrive_emulator]``
EMULATOR_TABLE = "_emulator"

SCENARIO_SPECIAL = {**SPECIAL, "plant": _build_plant, "initial": _build_initial}


def _drive_tables(raw: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """The file's tables apart from its drive families' emulator tables, and those typed
    by each family's emulated drives."""
    known = set(families.names())
    rest, tables = {}, {}
    for key, data in raw.items():
        if key == "drive_tables":           # the field that holds them, not a table
            raise ConfigError(f"{key}: unknown table")
        family = key[:-len(EMULATOR_TABLE)] if key.endswith(EMULATOR_TABLE) else None
        if family not in known:
            rest[key] = data
            continue
        drives = families.entry(family).load("emulator")
        config_type = getattr(drives, "config_type", None)
        if config_type is None or getattr(drives, "table", None) != key:
            raise ConfigError(f"{key}: the {family} drives have no emulator table")
        tables[key] = build(config_type, data, key)
    return rest, tables


def scenario_from_mapping(raw: Mapping[str, Any], base_dir: Path | None = None) -> Scenario:
    """:class:`Scenario` from an already parsed mapping (tables as in the TOML file);
    ``base_dir`` is where a relative ``[reference] file`` is read from. The law's tables
    are checked as the controller's loader checks them (firmware_py.control.registry)."""
    rest, tables = _drive_tables(raw)
    scenario = build_composite(Scenario, rest, SCENARIO_SPECIAL)
    if tables:
        scenario = dataclasses.replace(scenario, drive_tables=tables)
    return check_config(check_loaded(scenario, base_dir))


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file; errors name the file and ``table.key``."""
    raw = load_toml(path)
    try:
        return scenario_from_mapping(raw, Path(path).parent)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None


def scenario_path(name: str) -> Path:
    """Path of the bundled scenario ``name`` (``hil_bench/scenarios/<name>.toml``)."""
    return SCENARIO_DIR / f"{name}.toml"
