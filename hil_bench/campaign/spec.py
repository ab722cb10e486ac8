"""A campaign spec (``campaigns/*.toml``): base scenario, uncertain inputs, design, criteria.

``load_spec(path) -> CampaignSpec``; every error names the file and the bad key. Tables:

* ``[campaign]`` name, base (a bundled scenario name or a path relative to the spec), draws,
  laws (each draw is run once per law variant, so the variants are paired on the same
  draws: ``adaptive``, ``nonadaptive``, ``integral``, the non-adaptive law with integral
  action, ``adaptive_integral``, the adaptive law with integral action, the last two for a
  base law that has it, ``firmware_py.control.registry.INTEGRAL_KINDS``, and
  ``adaptive_integral_learnt``, that law with the learnt-frequency component of its basis
  (a base law in ``INTEGRAL_KINDS`` and ``FREQUENCY_KINDS``)),
  design (``lhs``, ``sobol``, ``random``), seed (the root entropy of every run's seeds), mode
  (``offline`` or ``hil``), duration_s, batch_size, auth (``hil`` mode: every node of each
  run authenticates its frames under a throwaway key of the run's own, docs/protocol.md);
* ``[criteria]`` what a run must meet to pass;
* ``[faults]`` when an injected fault (input key ``fault``) starts and how long it lasts;
* ``[[inputs]]`` key (a scenario ``table.key``, ``table.key[i]`` for one element of a list, or
  a derived key: ``floor.slope_deg``, ``floor.slope_dir_deg``, ``fault``), dist
  (``uniform`` low/high, ``normal`` mean/std, ``lognormal`` median/sigma, both truncated to
  low/high, ``categorical`` values), modes (the run modes it applies to).
"""

from __future__ import annotations

import hashlib
import math
import re
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

from firmware_py.config.typed import ConfigError, build, load_toml, require
from hil_bench.campaign.keys import DERIVED_KEYS, NO_FAULT, check_key, is_plain_key
from hil_bench.emulator.config import FAULT_KINDS, FaultEvent
from hil_bench.scenario import scenario_path

__all__ = ["SPEC_DIR", "spec_path", "CampaignInfo", "Criteria", "FaultWindow", "InputSpec",
           "CampaignSpec", "load_spec", "spec_from_text", "DERIVED_KEYS", "LAWS", "DEFAULT_LAWS",
           "ADAPTIVE_LAWS", "INTEGRAL_LAWS", "LEARNT_LAWS", "NO_FAULT"]

#: the shipped specs (package data; ``campaigns/`` at the repository root links here)
SPEC_DIR = Path(__file__).parent / "specs"
#: the law variants a campaign can run; the first is the one the others are compared with
LAWS: tuple[str, ...] = ("adaptive", "nonadaptive", "integral", "adaptive_integral",
                         "adaptive_integral_learnt")
#: the variants run with adaptation (``[law] adaptive``), with integral action (``integral``),
#: with the learnt-frequency component (``[law.frequency] enabled``: the base's settings when
#: it enables them, else ``firmware_py.control.ball_robot.LEARNT_FREQUENCY``)
ADAPTIVE_LAWS: tuple[str, ...] = ("adaptive", "adaptive_integral", "adaptive_integral_learnt")
INTEGRAL_LAWS: tuple[str, ...] = ("integral", "adaptive_integral", "adaptive_integral_learnt")
LEARNT_LAWS: tuple[str, ...] = ("adaptive_integral_learnt",)
DEFAULT_LAWS: tuple[str, ...] = ("adaptive", "nonadaptive")


@dataclass(frozen=True)
class CampaignInfo:
    """``[campaign]``: see the module docstring."""

    name: str
    base: str
    draws: int
    laws: tuple[str, ...] = DEFAULT_LAWS
    design: Literal["lhs", "sobol", "random"] = "lhs"
    seed: int = 0
    mode: Literal["offline", "hil"] = "offline"
    duration_s: float | None = None
    batch_size: int = 20
    description: str = ""
    auth: bool = False

    def __post_init__(self) -> None:
        require(re.fullmatch(r"[A-Za-z0-9_-]+", self.name) is not None, "name",
                f"letters, digits, '_' and '-' only, got {self.name!r}")
        require(self.draws >= 1, "draws", f"must be >= 1, got {self.draws!r}")
        require(len(self.laws) >= 1 and len(set(self.laws)) == len(self.laws), "laws",
                f"one or more distinct names, got {list(self.laws)!r}")
        for law in self.laws:
            require(law in LAWS, "laws", f"{law!r} is not one of {list(LAWS)}")
        require(self.design != "sobol" or self.draws & (self.draws - 1) == 0, "draws",
                f"a Sobol design needs a power of two, got {self.draws!r}")
        require(self.seed >= 0, "seed", f"must be >= 0, got {self.seed!r}")
        require(self.duration_s is None or self.duration_s > 0, "duration_s",
                f"must be > 0, got {self.duration_s!r}")
        require(self.batch_size >= 1, "batch_size", f"must be >= 1, got {self.batch_size!r}")
        require(not self.auth or self.mode == "hil", "auth",
                "authentication is a property of the bus: it needs mode = \"hil\"")


@dataclass(frozen=True)
class Criteria:
    """``[criteria]``: a run passes when it completed (if required), its position error
    over the last quarter is within ``rms_e_tail_max`` (RMS) and ``max_abs_e_tail_max``
    [m], and the pendulum never left ``max_abs_q_max`` [rad] (None: not checked)."""

    require_completed: bool = True
    rms_e_tail_max: float | None = 0.02
    max_abs_e_tail_max: float | None = None
    max_abs_q_max: float | None = None

    def __post_init__(self) -> None:
        for name in ("rms_e_tail_max", "max_abs_e_tail_max", "max_abs_q_max"):
            v = getattr(self, name)
            require(v is None or v > 0, name, f"must be > 0, got {v!r}")


@dataclass(frozen=True)
class FaultWindow:
    """``[faults]``: an injected fault acts on ``target`` from ``start_s`` for
    ``duration_s`` (None: to the end); ``fraction`` / ``delay_s`` of drop/delay faults."""

    target: str = "all"
    start_s: float = 8.0
    duration_s: float | None = 1.0
    fraction: float = 0.5
    delay_s: float = 0.02

    def __post_init__(self) -> None:
        # the checks of the event every draw's fault becomes (faults_for), at load rather
        # than in the first run that injects one
        FaultEvent(kind=FAULT_KINDS[0], target=self.target, start_s=self.start_s,
                   duration_s=self.duration_s, fraction=self.fraction, delay_s=self.delay_s)


@dataclass(frozen=True)
class InputSpec:
    """One ``[[inputs]]`` entry (module docstring)."""

    key: str
    dist: Literal["uniform", "normal", "lognormal", "categorical"] = "uniform"
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    std: float | None = None
    median: float | None = None
    sigma: float | None = None
    values: tuple[str, ...] = ()
    modes: tuple[str, ...] = ("offline", "hil")
    name: str = ""

    def __post_init__(self) -> None:
        require(self.key in DERIVED_KEYS or is_plain_key(self.key), "key",
                f"expected 'table.key', 'table.key[i]' or one of {list(DERIVED_KEYS)}, "
                f"got {self.key!r}")
        for m in self.modes:
            require(m in ("offline", "hil"), "modes", f"{m!r} is not 'offline' or 'hil'")
        if self.dist == "categorical":
            require(len(self.values) >= 1, "values", "a categorical input needs values")
            if self.key == "fault":
                for v in self.values:
                    require(v == NO_FAULT or v in FAULT_KINDS, "values",
                            f"{v!r} is not {NO_FAULT!r} or one of {list(FAULT_KINDS)}")
            return
        require(self.key != "fault", "dist", "the fault input is categorical")
        require(self.low is not None and self.high is not None, "low",
                f"a {self.dist} input needs low and high bounds")
        require(math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high,
                "high", f"needs low < high, got low={self.low!r}, high={self.high!r}")
        if self.dist == "normal":
            require(self.mean is not None and self.std is not None and self.std > 0, "std",
                    "a normal input needs mean and std > 0")
        if self.dist == "lognormal":
            require(self.median is not None and self.median > 0 and self.sigma is not None
                    and self.sigma > 0 and self.low > 0, "sigma",
                    "a lognormal input needs median > 0, sigma > 0 and low > 0")

    @property
    def label(self) -> str:
        return self.name or self.key

    @property
    def categorical(self) -> bool:
        return self.dist == "categorical"


@dataclass(frozen=True)
class CampaignSpec:
    """A whole spec; ``text`` is the file as read (shipped to the workers, hashed)."""

    campaign: CampaignInfo
    criteria: Criteria
    faults: FaultWindow
    inputs: tuple[InputSpec, ...]
    base_path: Path
    text: str = field(repr=False, default="")
    base_text: str = field(repr=False, default="")
    path: Path | None = None
    disabled: tuple[str, ...] = ()

    @property
    def n_runs(self) -> int:
        """Runs of the whole campaign: every draw once per law variant."""
        return self.campaign.draws * len(self.campaign.laws)

    def split(self, index: int) -> tuple[int, str]:
        """Run ``index`` -> (draw index, law variant); the variants of a draw are adjacent."""
        if not 0 <= index < self.n_runs:
            raise IndexError(f"run index {index} outside 0..{self.n_runs - 1}")
        n = len(self.campaign.laws)
        return index // n, self.campaign.laws[index % n]

    @property
    def digest(self) -> str:
        """sha256 of the spec text (and of the inputs switched off): a store belongs to
        exactly one spec."""
        extra = "" if not self.disabled else "\n#without " + ",".join(self.disabled)
        return hashlib.sha256((self.text + extra).encode()).hexdigest()[:16]

    def without(self, key: str) -> CampaignSpec:
        """The same draws with input ``key`` drawn but not applied in any mode (e.g. the
        bus runs without their injected faults): the design keeps its dimension, so every
        other input keeps its values."""
        if key not in {i.key for i in self.inputs}:
            raise ConfigError(f"--without {key!r}: no such input in the spec")
        inputs = tuple(replace(i, modes=()) if i.key == key else i for i in self.inputs)
        return replace(self, inputs=inputs, disabled=tuple(sorted({*self.disabled, key})))

    def with_mode(self, mode: str) -> CampaignSpec:
        """The same spec and draws in another run mode."""
        return replace(self, campaign=replace(self.campaign, mode=mode))


def _resolve_base(base: str, spec_dir: Path) -> Path:
    if base.endswith(".toml"):
        p = Path(base)
        return p if p.is_absolute() else (spec_dir / p).resolve()
    p = scenario_path(base)
    require(p.exists(), "campaign.base", f"no bundled scenario {base!r} ({p})")
    return p


def spec_from_mapping(raw: dict[str, Any], spec_dir: Path, text: str = "",
                      path: Path | None = None) -> CampaignSpec:
    for key in raw:
        require(key in ("campaign", "criteria", "faults", "inputs"), key,
                "unknown table (expected campaign, criteria, faults, inputs)")
    require("campaign" in raw, "campaign", "missing required table")
    info = build(CampaignInfo, raw["campaign"], "campaign")
    criteria = build(Criteria, raw.get("criteria", {}), "criteria")
    faults = build(FaultWindow, raw.get("faults", {}), "faults")
    items = raw.get("inputs", [])
    require(isinstance(items, list), "inputs", "expected an array of tables [[inputs]]")
    inputs = tuple(build(InputSpec, d, f"inputs[{i}]") for i, d in enumerate(items))
    keys = [i.key for i in inputs]
    require(len(set(keys)) == len(keys), "inputs", f"a key appears twice in {keys!r}")
    base = _resolve_base(info.base, spec_dir)
    require(base.exists(), "campaign.base", f"no such scenario file {base}")
    spec = CampaignSpec(info, criteria, faults, inputs, base, text, base.read_text(), path)
    _check_against_base(spec)
    return spec


def _check_against_base(spec: CampaignSpec) -> None:
    """Every input key must exist in the base scenario (or be derived): a typo is an error
    here, not a campaign of identical runs."""
    raw = tomllib.loads(spec.base_text)
    for law in spec.campaign.laws:
        if law in LEARNT_LAWS:
            from firmware_py.control.registry import FREQUENCY_KINDS

            kind = raw.get("law", {}).get("kind")
            require(kind in FREQUENCY_KINDS, "campaign.laws",
                    f"{law!r} needs a base law with a learnt frequency "
                    f"({list(FREQUENCY_KINDS)}), the base's is {kind!r}")
        if law not in INTEGRAL_LAWS:
            continue
        from firmware_py.control.registry import INTEGRAL_KINDS

        kind = raw.get("law", {}).get("kind")
        require(kind in INTEGRAL_KINDS, "campaign.laws",
                f"{law!r} needs a base law with integral action ({list(INTEGRAL_KINDS)}), "
                f"the base's is {kind!r}")
    for i, inp in enumerate(spec.inputs):
        if inp.key not in DERIVED_KEYS:
            try:
                check_key(raw, inp.key, inp.values[0] if inp.categorical else inp.low)
            except ConfigError as exc:
                raise ConfigError(f"inputs[{i}].key: {exc}") from None
        if spec.campaign.mode in inp.modes and inp.key.startswith("floor."):
            require("plant" in raw, f"inputs[{i}].key", "the base scenario has no [plant]")


def spec_from_text(text: str, spec_dir: Path, path: Path | None = None) -> CampaignSpec:
    """A spec from its TOML text (the workers' way: the text travels, not the file)."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"not valid TOML: {exc}") from None
    return spec_from_mapping(raw, spec_dir, text, path)


def spec_path(name_or_path: str | Path) -> Path:
    """A spec file: a path as given, or a bare name of a shipped spec (``robot``)."""
    p = Path(name_or_path)
    if p.suffix != ".toml" and p.parent == Path(".") and not p.exists():
        return SPEC_DIR / f"{p.name}.toml"
    return p


def load_spec(path: str | Path) -> CampaignSpec:
    """Read and validate a campaign spec (a path or a shipped name); errors name the file
    and the key."""
    path = spec_path(path)
    load_toml(path)      # a clear error for a missing file or bad TOML
    try:
        return spec_from_text(path.read_text(), path.resolve().parent, path)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
