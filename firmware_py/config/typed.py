"""Build frozen dataclasses from TOML tables, with errors that name the bad key.

Every parameter of the project lives in a frozen dataclass. A TOML table is turned
into one by :func:`build`, which checks each key against the dataclass fields and
their type hints and reports the dotted path of the first bad key together with the
offending value, e.g. ``ConfigError: law.gains.k: expected a number, got 'fast'``.

Supported field types: ``bool``, ``int``, ``float`` (ints are accepted), ``str``,
``typing.Literal[...]``, ``tuple[float, ...]`` / ``tuple[int, ...]`` / fixed-length
tuples, nested frozen dataclasses, ``X | None`` and ``dict[str, X]``. A dataclass can
add checks of its own in ``__post_init__`` with :func:`require` (or any
``ValueError``), naming the key relative to the table: the error is re-raised with
the table's path in front.

>>> from dataclasses import dataclass
>>> @dataclass(frozen=True)
... class Gains:
...     k: float
...     kw: float = 1.0
>>> build(Gains, {"k": 2}, "law.gains")
Gains(k=2.0, kw=1.0)
>>> build(Gains, {"k": 2, "kk": 1}, "law.gains")
Traceback (most recent call last):
...
firmware_py.config.typed.ConfigError: law.gains.kk: unknown key (expected one of: k, kw)
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal, TypeVar, get_args, get_origin, get_type_hints

__all__ = ["ConfigError", "build", "load_toml", "require"]

T = TypeVar("T")


class ConfigError(ValueError):
    """A configuration value is missing, unknown, of the wrong type or out of range."""


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file, turning a missing, unreadable, binary or malformed file into a
    :class:`ConfigError` naming the file."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such config file") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a directory, not a config file") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the config file: {exc.strerror}") from None
    except UnicodeDecodeError as exc:   # tomllib decodes the whole file first
        raise ConfigError(f"{path}: not a TOML file (not UTF-8 text: byte "
                          f"0x{exc.object[exc.start]:02X} at offset {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None


def require(condition: bool, where: str, message: str) -> None:
    """Raise :class:`ConfigError` at ``where`` unless ``condition`` holds."""
    if not condition:
        raise ConfigError(f"{where}: {message}")


def _join(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


def _convert(tp: Any, value: Any, where: str) -> Any:
    origin = get_origin(tp)
    if tp is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        options = get_args(tp)
        if value is None and type(None) in options:
            return None
        errors = []
        for option in options:
            if option is type(None):
                continue
            try:
                return _convert(option, value, where)
            except ConfigError as exc:
                errors.append(str(exc))
        raise ConfigError(errors[0] if len(errors) == 1 else f"{where}: {value!r} fits none of "
                          f"{[getattr(o, '__name__', str(o)) for o in options]}")
    if origin is Literal:
        choices = get_args(tp)
        if value not in choices:
            raise ConfigError(f"{where}: {value!r} is not one of {list(choices)}")
        return value
    if dataclasses.is_dataclass(tp):
        return build(tp, value, where)
    if origin is tuple:
        args = get_args(tp)
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{where}: expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v, f"{where}[{i}]") for i, v in enumerate(value))
        if len(args) != len(value):
            raise ConfigError(f"{where}: expected {len(args)} values, got {len(value)}")
        pairs = enumerate(zip(args, value, strict=True))
        return tuple(_convert(a, v, f"{where}[{i}]") for i, (a, v) in pairs)
    if origin is dict:
        key_tp, val_tp = get_args(tp)
        if not isinstance(value, Mapping):
            raise ConfigError(f"{where}: expected a table, got {value!r}")
        return {_convert(key_tp, k, where): _convert(val_tp, v, _join(where, str(k)))
                for k, v in value.items()}
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{where}: expected a number, got {value!r}")
        if not math.isfinite(value):
            raise ConfigError(f"{where}: expected a finite number, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {value!r}")
        return value
    raise TypeError(f"{where}: unsupported field type {tp!r}")  # a bug in a schema, not input


def build(cls: type[T], data: Any, where: str = "") -> T:
    """Build the frozen dataclass ``cls`` from the mapping ``data``.

    Unknown keys, missing required keys, wrong types and non-finite numbers raise
    :class:`ConfigError` naming the dotted path ``where.key`` and the value.
    """
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where or '<root>'}: expected a table, got {data!r}")
    hints = get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = [k for k in data if k not in fields]
    if unknown:
        raise ConfigError(f"{_join(where, unknown[0])}: unknown key "
                          f"(expected one of: {', '.join(fields)})")
    kwargs = {}
    for name, field in fields.items():
        if name in data:
            kwargs[name] = _convert(hints[name], data[name], _join(where, name))
        elif (field.default is dataclasses.MISSING
              and field.default_factory is dataclasses.MISSING):
            raise ConfigError(f"{_join(where, name)}: missing required key")
    try:
        return cls(**kwargs)
    except ValueError as exc:  # ConfigError from __post_init__ names keys relative to the table
        raise ConfigError(f"{where}.{exc}" if where else str(exc)) from None
