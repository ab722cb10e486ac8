"""The controller's configuration composite: the scenario tables the controller process needs.

``read_controller_config(path)`` reads one scenario TOML file (docs/api-control.md §3) and
builds :class:`ControllerConfig`. Every field of the composite is built from the table of the
same name with :func:`firmware_py.config.typed.build`; ``[model]`` is typed by
``scenario.system``. ``[law.gains]`` depends on the law, so it is typed by the law registry,
which also plans a path reference: :func:`firmware_py.control.registry.load_controller_config`
is this reading followed by those checks, what a caller that runs a law loads a file with.
Configuration imports nothing of the laws (no compiled kernel is loaded to read a file).
Other areas add ONE optional field for their own table; nothing else needs editing.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, get_args, get_origin, get_type_hints

from can_protocol import families
from can_protocol.ids import BusConfig
from firmware_py.config.auth import AuthConfig
from firmware_py.config.drives import DrivesConfig, build_drives
from firmware_py.config.law import AdaptationConfig, LawConfig, LimitsConfig
from firmware_py.config.localizer import LocalizerParams
from firmware_py.config.overrides import override_mapping
from firmware_py.config.reference import ReferenceConfig
from firmware_py.config.runtime import RuntimeConfig
from firmware_py.config.sensors import EncoderSpec, EstimatorParams, ImuSpec
from firmware_py.config.typed import ConfigError, build, load_toml, require
from firmware_py.model.params import BallParams, HoopParams

__all__ = [
    "ScenarioInfo", "ReferenceConfig", "LimitsConfig", "AdaptationConfig", "LawConfig",
    "ControllerConfig", "read_controller_config", "parse_controller_config", "errors_named",
    "build_composite", "BENCH_ONLY_TABLES", "bench_only", "params_class", "check_loaded",
    "check_drives",
]

# Tables of a scenario file that only the bench reads; the controller accepts and ignores
# them, and every registered drive family's emulator table (``[<family>_emulator]``,
# bench_only).
BENCH_ONLY_TABLES: tuple[str, ...] = ("plant", "initial", "sim", "faults", "motors",
                                      "localizer_sim")


def bench_only(table: str) -> bool:
    """Whether scenario table ``table`` is the bench's alone (the controller skips it)."""
    return table in BENCH_ONLY_TABLES or (
        table.endswith("_emulator") and table[:-len("_emulator")] in families.names())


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
    auth: AuthConfig | None = None


def params_class(system: str) -> type:
    """Parameter dataclass of a system (``HoopParams`` | ``BallParams``)."""
    return HoopParams if system == "hoop" else BallParams


def _build_law(data: Any, where: str, system: str) -> LawConfig:
    """``[law]`` typed but for ``[law.gains]``, kept as the file's mapping: the law
    registry types it (:func:`firmware_py.control.registry.check_law`)."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: expected a table, got {data!r}")
    raw = dict(data)
    gains = raw.pop("gains", {})
    require(isinstance(gains, Mapping), f"{where}.gains", f"expected a table, got {gains!r}")
    return dataclasses.replace(build(LawConfig, raw, where), gains=dict(gains))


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


def parse_controller_config(raw: Mapping[str, Any], base_dir: Path | None = None
                            ) -> ControllerConfig:
    """:class:`ControllerConfig` from an already parsed scenario mapping, its tables typed
    and checked but for the law's (``base_dir``: the folder a relative ``[reference] file``
    is read from; None = the working directory).
    :func:`firmware_py.control.registry.controller_config_from_mapping` adds the law's."""
    from_scenario = tuple(t for t in raw if t not in {f.name for f in
                                                       dataclasses.fields(ControllerConfig)})
    ignore = tuple(t for t in from_scenario if bench_only(t))
    cfg = build_composite(ControllerConfig, raw, SPECIAL, ignore)
    return check_loaded(cfg, base_dir)


def check_loaded(cfg: Any, base_dir: Path | None = None) -> Any:
    """The checks of a built composite that look across its tables and need no law, at
    load: :func:`check_drives`, then a relative ``[reference] file`` made absolute (from
    ``base_dir``). Returns the composite."""
    check_drives(cfg)
    ref = cfg.reference
    if ref.file and not Path(ref.file).is_absolute():
        f = (base_dir / ref.file) if base_dir is not None else Path(ref.file)
        cfg = dataclasses.replace(cfg, reference=dataclasses.replace(ref, file=str(f.resolve())))
    return cfg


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


@contextmanager
def errors_named(path: str | Path, overrides: Sequence[str] = ()) -> Iterator[None]:
    """Re-raise a :class:`ConfigError` of the block with the file (and the overrides) it
    comes from in front, unless it names the file already."""
    where = f"{path} (with --set {' '.join(overrides)})" if overrides else str(path)
    try:
        yield
    except ConfigError as exc:
        if str(exc).startswith(f"{path}: "):     # load_toml's errors name the file already
            raise
        raise ConfigError(f"{where}: {exc}") from None


def read_controller_config(path: str | Path, overrides: Iterable[str] = ()
                           ) -> ControllerConfig:
    """Read a scenario TOML file and build the controller's view of it but for the law's
    tables (:func:`parse_controller_config`), with the ``KEY=VALUE`` ``overrides`` set
    first (:mod:`firmware_py.config.overrides`: they pass the same checks as the file).
    :func:`firmware_py.control.registry.load_controller_config` adds the law's checks.

    Errors (:class:`ConfigError`) name the file (and the overrides) and the bad
    ``table.key`` with its value.
    """
    overrides = list(overrides)
    with errors_named(path, overrides):
        raw = override_mapping(load_toml(path), overrides)
        return parse_controller_config(raw, Path(path).parent)
