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

from can_protocol.ids import BusConfig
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
from hil_bench.emulator.cubemars.config import CubeMarsEmulatorConfig
from hil_bench.emulator.localizer import LocalizerSimConfig
from hil_bench.emulator.moteus.config import MoteusEmulatorConfig
from hil_bench.emulator.odrive.config import ODriveEmulatorConfig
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
    """All tables of one scenario file. Other areas add ONE optional field for their table."""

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
    odrive_emulator: ODriveEmulatorConfig | None = None
    moteus_emulator: MoteusEmulatorConfig | None = None
    cubemars_emulator: CubeMarsEmulatorConfig | None = None
    localizer: LocalizerParams | None = None
    localizer_sim: LocalizerSimConfig | None = None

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


SCENARIO_SPECIAL = {**SPECIAL, "plant": _build_plant, "initial": _build_initial}


def scenario_from_mapping(raw: Mapping[str, Any], base_dir: Path | None = None) -> Scenario:
    """:class:`Scenario` from an already parsed mapping (tables as in the TOML file);
    ``base_dir`` is where a relative ``[reference] file`` is read from. The law's tables
    are checked as the controller's loader checks them (firmware_py.control.registry)."""
    return check_config(check_loaded(build_composite(Scenario, raw, SCENARIO_SPECIAL), base_dir))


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
