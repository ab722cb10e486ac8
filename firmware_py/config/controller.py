"""The controller's configuration composite: the scenario tables the controller process needs.

``load_controller_config(path)`` reads one scenario TOML file (docs/api-control.md §3) and
builds :class:`ControllerConfig`. Every field of the composite is built from the table of the
same name with :func:`firmware_py.config.typed.build`; the system-dependent tables
(``[model]`` by ``scenario.system``, ``[law.gains]`` by ``law.kind``) are typed here. Other
areas add ONE optional field for their own table; nothing else needs editing.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, get_args, get_origin, get_type_hints

from can_protocol.ids import BusConfig
from firmware_py.config.drives import DrivesConfig, build_drives
from firmware_py.config.localizer import LocalizerParams
from firmware_py.config.overrides import override_mapping
from firmware_py.config.runtime import RuntimeConfig
from firmware_py.config.sensors import EncoderSpec, EstimatorParams, ImuSpec
from firmware_py.config.typed import ConfigError, build, load_toml, require
from firmware_py.control import registry
from firmware_py.control.basis import BasisConfig
from firmware_py.control.frequency import FrequencyConfig
from firmware_py.control.paths import PATH_KINDS, PathLimits, path_from_config
from firmware_py.model.params import BallParams, HoopParams

__all__ = [
    "ScenarioInfo", "ReferenceConfig", "LimitsConfig", "AdaptationConfig", "LawConfig",
    "ControllerConfig", "load_controller_config", "controller_config_from_mapping",
    "build_composite", "BENCH_ONLY_TABLES", "params_class", "check_reference",
    "check_loaded", "check_drives",
]

# Tables of a scenario file that only the bench reads; the controller accepts and ignores them.
BENCH_ONLY_TABLES: tuple[str, ...] = ("plant", "initial", "sim", "faults", "motors",
                                      "odrive_emulator", "moteus_emulator",
                                      "cubemars_emulator", "localizer_sim")


@dataclass(frozen=True)
class ScenarioInfo:
    """``[scenario]``: name, system (hoop | ball), simulated duration [s], free text."""

    name: str
    system: Literal["hoop", "ball"]
    duration_s: float
    description: str = ""

    def __post_init__(self) -> None:
        require(self.duration_s > 0.0, "duration_s", f"must be > 0, got {self.duration_s!r}")


@dataclass(frozen=True)
class ReferenceConfig:
    """``[reference]``.

    kind "quintic" (hoop): rest-to-rest ``s_r`` from ``start`` to ``stop`` [m] in
    ``duration_s``, then held. kind "circle" (ball; "rolling" is its old name):
    ``x_r' = A(x_r) omega_r`` with ``omega_r = omega_amp (cos(omega_rate t), -sin(omega_rate t),
    0)`` from ``x0`` (Figs 5-6). Planar paths of the ball robot law, from ``x0[0:2]``
    (firmware_py.control.paths, docs/ball-robot.md "Paths"): "line" (``length`` [m] at
    ``heading_deg``), "lemniscate" (figure-eight of half-width ``size`` [m], peak ``speed``,
    smooth start over ``ramp_s``), "waypoints" (``points`` [[x, y], ...] in m) and
    "path_file" (CSV ``file``, header ``x,y`` or ``t,x,y``, relative to the scenario file);
    ``speed`` the cruise speed [m/s], ``corner_tolerance`` how far [m] a corner blend may pass
    from a waypoint (0: stop at each), ``[reference.limits]`` the speed, acceleration and
    jerk limits (defaults from the model). "setpoint": velocity setpoints from an operator
    (``Setpoint`` frames), braking to rest when none arrives for ``timeout_s`` [s].
    """

    kind: Literal["quintic", "rolling", "circle", "line", "lemniscate", "waypoints",
                  "path_file", "setpoint"]
    start: float = 0.0
    stop: float = 1.0
    duration_s: float = 5.0
    omega_amp: float = 1.0
    omega_rate: float = math.pi / 10.0
    x0: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)
    speed: float = 0.2
    length: float = 1.0
    heading_deg: float = 0.0
    size: float = 1.0
    ramp_s: float | None = None
    points: tuple[tuple[float, float], ...] = ()
    file: str = ""
    corner_tolerance: float = 0.01
    limits: PathLimits = field(default_factory=PathLimits)
    timeout_s: float = 0.3

    def __post_init__(self) -> None:
        require(self.timeout_s > 0.0, "timeout_s", f"must be > 0, got {self.timeout_s!r}")
        require(self.duration_s > 0.0, "duration_s", f"must be > 0, got {self.duration_s!r}")
        require(abs(self.x0[3]) < 1.4, "x0",
                f"v_o = {self.x0[3]!r} too near the chart singularity |v_o| = pi/2")


@dataclass(frozen=True)
class LimitsConfig:
    """``[law.limits]``: torque clamp [N m], slew limit [N m/s] (None = unlimited, the paper),
    singularity guard on the smallest singular value of the control gain."""

    tau_max: float | None = None
    tau_rate_max: float | None = None
    sigma_min: float = 1e-6

    def __post_init__(self) -> None:
        require(self.tau_max is None or self.tau_max > 0, "tau_max",
                f"must be > 0, got {self.tau_max!r}")
        require(self.tau_rate_max is None or self.tau_rate_max > 0, "tau_rate_max",
                f"must be > 0, got {self.tau_rate_max!r}")
        require(self.sigma_min >= 0, "sigma_min", f"must be >= 0, got {self.sigma_min!r}")


@dataclass(frozen=True)
class AdaptationConfig:
    """``[law.adaptation]`` (robot variants): sigma-modification rate [1/s], projection bound
    on each parameter vector's norm (None = none), restriction of the updates to the
    subspaces the inputs can act on, adaptation gain."""

    sigma: float = 0.0
    bound: float | None = None
    subspace: bool = False
    gain: float = 1.0

    def __post_init__(self) -> None:
        require(self.sigma >= 0, "sigma", f"must be >= 0, got {self.sigma!r}")
        require(self.bound is None or self.bound > 0, "bound", f"must be > 0, got {self.bound!r}")
        require(self.gain > 0, "gain", f"must be > 0, got {self.gain!r}")


@dataclass(frozen=True)
class LawConfig:
    """``[law]``: kind (registry key), adaptive or the non-adaptive baseline, typed gains;
    ``[law.frequency]`` the learnt frequency of a Fourier basis (hoop_robot; off by default)."""

    kind: str
    adaptive: bool = True
    gains: Any = field(default_factory=dict)
    basis: BasisConfig = field(default_factory=BasisConfig)
    limits: LimitsConfig = field(default_factory=LimitsConfig)
    adaptation: AdaptationConfig = field(default_factory=AdaptationConfig)
    frequency: FrequencyConfig = field(default_factory=FrequencyConfig)


@dataclass(frozen=True)
class ControllerConfig:
    """What the controller process needs from a scenario file."""

    scenario: ScenarioInfo
    model: HoopParams | BallParams
    reference: ReferenceConfig
    law: LawConfig
    runtime: RuntimeConfig | None = None
    imu: ImuSpec | None = None
    encoders: EncoderSpec | None = None
    estimator: EstimatorParams | None = None
    bus: BusConfig | None = None
    drives: DrivesConfig | None = None
    localizer: LocalizerParams | None = None


def params_class(system: str) -> type:
    """Parameter dataclass of a system (``HoopParams`` | ``BallParams``)."""
    return HoopParams if system == "hoop" else BallParams


def _build_law(data: Any, where: str, system: str) -> LawConfig:
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: expected a table, got {data!r}")
    raw = dict(data)
    gains = raw.pop("gains", {})
    law = build(LawConfig, raw, where)
    if law.kind not in registry.KINDS:
        raise ConfigError(f"{where}.kind: {law.kind!r} is not one of {sorted(registry.KINDS)}")
    law_system = registry.KINDS[law.kind][1]
    require(law_system == system, f"{where}.kind",
            f"{law.kind!r} is a {law_system} law, the scenario's system is {system!r}")
    if law.frequency.enabled:
        require(law.kind in FREQUENCY_KINDS, f"{where}.frequency.enabled",
                f"a learnt frequency is implemented for {list(FREQUENCY_KINDS)}, not {law.kind!r}")
        require(law.basis.kind == "fourier", f"{where}.frequency.enabled",
                f"a learnt frequency needs [law.basis] kind = 'fourier', got {law.basis.kind!r}")
        w_fix = 2.0 * math.pi / law.basis.param
        fq = law.frequency
        require(fq.w_min <= w_fix <= fq.w_max, f"{where}.basis.window_s",
                f"its fundamental {w_fix:.6g} rad/s is outside [law.frequency] "
                f"[w_min, w_max] = [{fq.w_min:g}, {fq.w_max:g}]")
    if not registry.available(law.kind):
        # the module is missing: keep the raw gains, make_law reports it
        return dataclasses.replace(law, gains=dict(gains))
    typed = build(registry.gains_class(law.kind), gains, f"{where}.gains")
    return dataclasses.replace(law, gains=typed)


# laws whose basis can follow the frequency estimator (firmware_py.control.frequency)
FREQUENCY_KINDS: tuple[str, ...] = ("hoop_robot",)

Special = dict[str, Callable[[Any, str, str], Any]]
SPECIAL: Special = {
    "model": lambda data, where, system: build(params_class(system), data, where),
    "law": _build_law,
    "drives": build_drives,
}


def _table_type(tp: Any) -> Any:
    if get_origin(tp) in (typing.Union, types.UnionType):
        options = [a for a in get_args(tp) if a is not type(None)]
        if len(options) == 1:
            return options[0]
    return tp


def build_composite(cls: type, raw: Mapping[str, Any], special: Special,
                    ignore: tuple[str, ...] = ()) -> Any:
    """Build a composite dataclass whose fields are whole tables of a scenario file.

    ``special`` maps a field to ``builder(data, where, system)`` for system-dependent tables;
    every other field is ``build(type, raw[name], name)``. Unknown tables raise
    :class:`ConfigError` naming them; ``ignore`` lists tables accepted and skipped.
    """
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key in raw:
        if key not in fields and key not in ignore:
            raise ConfigError(f"{key}: unknown table (expected one of: {', '.join(fields)})")
    if "scenario" not in raw:
        raise ConfigError("scenario: missing required table")
    info = build(ScenarioInfo, raw["scenario"], "scenario")
    hints = get_type_hints(cls)
    kwargs: dict[str, Any] = {}
    for name, f in fields.items():
        if name not in raw:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ConfigError(f"{name}: missing required table")
            continue
        if name == "scenario":
            kwargs[name] = info
        elif name in special:
            kwargs[name] = special[name](raw[name], name, info.system)
        else:
            kwargs[name] = build(_table_type(hints[name]), raw[name], name)
    return cls(**kwargs)


def controller_config_from_mapping(raw: Mapping[str, Any], base_dir: Path | None = None
                                   ) -> ControllerConfig:
    """:class:`ControllerConfig` from an already parsed scenario mapping (``base_dir``: the
    folder a relative ``[reference] file`` is read from; None = the working directory)."""
    from_scenario = tuple(t for t in raw if t not in {f.name for f in
                                                       dataclasses.fields(ControllerConfig)})
    ignore = tuple(t for t in from_scenario if t in BENCH_ONLY_TABLES)
    cfg = build_composite(ControllerConfig, raw, SPECIAL, ignore)
    return check_loaded(cfg, base_dir)


def check_loaded(cfg: Any, base_dir: Path | None = None) -> Any:
    """The checks of a built composite that look across its tables, at load:
    :func:`check_drives`, then :func:`check_reference` (returns its ``cfg``)."""
    check_drives(cfg)
    return check_reference(cfg, base_dir)


def check_drives(cfg: Any) -> None:
    """The drive family of ``[drives] kind`` exists and can run the table (two joints
    for ODrive and moteus, free CAN ids): a :class:`ConfigError` at load, not when the
    controller starts."""
    drives = getattr(cfg, "drives", None)
    if drives is None:
        return
    # the families are plugins, imported only when a file names one (firmware_py.drives)
    from firmware_py.drives import family_class

    family_class(drives.kind).check_config(drives, cfg)


def check_reference(cfg: Any, base_dir: Path | None = None) -> Any:
    """Plan the path reference of ``cfg`` (a composite with ``reference``, ``model`` and
    ``law``: :class:`ControllerConfig` or the bench's scenario) once at load, so an
    infeasible path or a malformed file is a :class:`ConfigError` here
    (firmware_py.control.paths), not at the first control step;
    a relative ``[reference] file`` is made absolute (from ``base_dir``)."""
    ref = cfg.reference
    if ref.kind not in PATH_KINDS:
        return cfg
    require(cfg.law.kind == "ball_robot", "reference.kind",
            f"{ref.kind!r} is a path of the ball_robot law, not of {cfg.law.kind!r}")
    if ref.file and not Path(ref.file).is_absolute():
        f = (base_dir / ref.file) if base_dir is not None else Path(ref.file)
        ref = dataclasses.replace(ref, file=str(f.resolve()))
        cfg = dataclasses.replace(cfg, reference=ref)
    path_from_config(ref, cfg.model, cfg.law.gains)
    return cfg


def load_controller_config(path: str | Path, overrides: Iterable[str] = ()
                           ) -> ControllerConfig:
    """Read a scenario TOML file and build the controller's view of it, with the
    ``KEY=VALUE`` ``overrides`` set first (:mod:`firmware_py.config.overrides`: they pass
    the same checks as the file).

    Errors (:class:`ConfigError`) name the file (and the overrides) and the bad
    ``table.key`` with its value.
    """
    overrides = list(overrides)
    where = f"{path} (with --set {' '.join(overrides)})" if overrides else str(path)
    try:
        raw = override_mapping(load_toml(path), overrides)
        return controller_config_from_mapping(raw, Path(path).parent)
    except ConfigError as exc:
        if str(exc).startswith(f"{path}: "):     # load_toml's errors name the file already
            raise
        raise ConfigError(f"{where}: {exc}") from None
