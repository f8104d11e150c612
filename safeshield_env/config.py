"""Typed configuration: YAML files under ``configs/`` validated into frozen dataclasses.

Every config section is a dataclass; ``from_mapping`` checks keys and types and names the
offending field (``env.sensor.rate_hz``) in a [`ConfigError`][safeshield_env.errors.ConfigError].
Keyword arguments override the YAML values (``merge``).
"""

from __future__ import annotations

import dataclasses
import importlib.resources
import math
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

import yaml

from safeshield_env.errors import ConfigError

T = TypeVar("T")

#: The YAML configs shipped inside the package (``configs/env``, ``configs/shield``, ...). In a
#: checkout ``safeshield_env/configs`` is a link to the top-level ``configs/`` folder that users
#: read and copy; a wheel carries the files themselves.
CONFIG_DIR = Path(str(importlib.resources.files("safeshield_env") / "configs"))


def config_names(kind: str) -> list[str]:
    """Names of the shipped configs of ``kind`` (``env``, ``shield``, ``policy``, ...)."""
    return sorted(f.stem for f in (CONFIG_DIR / kind).glob("*.yaml"))


def config_path(kind: str, name: str | Path) -> Path:
    """Resolve ``name`` (a YAML path, or a bare name under ``configs/<kind>/``) to a file."""
    p = Path(name)
    if p.suffix in (".yaml", ".yml"):
        if p.is_file():
            return p
        raise ConfigError(f"{kind} config file {p} does not exist")
    cand = CONFIG_DIR / kind / f"{name}.yaml"
    if cand.is_file():
        return cand
    raise ConfigError(
        f"unknown {kind} config {str(name)!r}: not a file, and not one of {config_names(kind)}"
    )


def load_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML mapping; errors name the file."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"cannot read config file {path}: {exc.strerror}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"config file {path} is not valid YAML: {exc}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"config file {path} must hold a mapping, got {type(data).__name__}")
    return data


def merge(base: Mapping[str, Any], override: Mapping[str, Any]) -> dict[str, Any]:
    """Recursive dict merge: ``override`` wins; nested mappings are merged, not replaced."""
    out = dict(base)
    for k, v in override.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = merge(out[k], v)
        else:
            out[k] = v
    return out


def _check(value: Any, tp: Any, where: str) -> Any:
    """Coerce/validate ``value`` against annotation ``tp``; raise ConfigError naming ``where``."""
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for a in args:
            if a is type(None):
                continue
            try:
                return _check(value, a, where)
            except ConfigError as exc:
                errors.append(str(exc))
        raise ConfigError(errors[0] if errors else f"{where}: invalid value {value!r}")
    if origin is typing.Literal:
        if value not in args:
            raise ConfigError(f"{where}: {value!r} is not one of {list(args)}")
        return value
    if dataclasses.is_dataclass(tp):
        if isinstance(value, tp):
            return value
        if not isinstance(value, Mapping):
            raise ConfigError(f"{where}: expected a mapping, got {type(value).__name__}")
        return from_mapping(tp, value, where)
    if origin in (tuple, list):
        if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where}: expected a list, got {type(value).__name__} {value!r}")
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(value) != len(args):
                raise ConfigError(f"{where}: expected {len(args)} items, got {len(value)}")
            return tuple(_check(v, a, f"{where}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
        elt = args[0] if args else Any
        seq = [_check(v, elt, f"{where}[{i}]") for i, v in enumerate(value)]
        return tuple(seq) if origin is tuple else seq
    if origin in (dict, Mapping) or tp is dict:
        if not isinstance(value, Mapping):
            raise ConfigError(f"{where}: expected a mapping, got {type(value).__name__}")
        if args:
            return {str(k): _check(v, args[1], f"{where}.{k}") for k, v in value.items()}
        return dict(value)
    if tp is bool:
        if isinstance(value, (bool,)) or type(value).__name__ == "bool_":
            return bool(value)
        raise ConfigError(f"{where}: expected true/false, got {value!r}")
    if tp is int:
        if (
            isinstance(value, bool)
            or not isinstance(value, (int,))
            and not (hasattr(value, "__index__") and not isinstance(value, float))
        ):
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
        return int(value)
    if tp is float:
        if (
            isinstance(value, bool)
            or not isinstance(value, (int, float))
            and not hasattr(value, "__float__")
        ):
            raise ConfigError(f"{where}: expected a number, got {value!r}")
        f = float(value)
        if math.isnan(f):
            raise ConfigError(f"{where}: NaN is not a valid value")
        return f
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {value!r}")
        return value
    if isinstance(tp, type):
        if not isinstance(value, tp):
            raise ConfigError(f"{where}: expected {tp.__name__}, got {value!r}")
        return value
    return value


def from_mapping(cls: type[T], data: Mapping[str, Any], where: str = "") -> T:
    """Build dataclass ``cls`` from ``data``, checking keys and types recursively.

    Unknown keys, wrong types and values rejected by the dataclass's ``__post_init__`` raise
    ``ConfigError`` naming the dotted field path (``where``).
    """
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where or cls.__name__}: expected a mapping, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - set(fields))
    prefix = f"{where}." if where else ""
    if unknown:
        raise ConfigError(
            f"unknown config key {prefix}{unknown[0]!r}; known keys: {sorted(fields)}"
        )
    kwargs = {k: _check(v, hints[k], f"{prefix}{k}") for k, v in data.items()}
    try:
        return cls(**kwargs)
    except ConfigError as exc:
        raise ConfigError(
            f"{prefix}{exc}" if where and not str(exc).startswith(where) else str(exc)
        ) from None
    except TypeError as exc:
        raise ConfigError(f"{where or cls.__name__}: {exc}") from None


def require(cond: bool, field: str, msg: str) -> None:
    """Raise ConfigError(``field: msg``) unless ``cond``; used in ``__post_init__`` checks."""
    if not cond:
        raise ConfigError(f"{field}: {msg}")
