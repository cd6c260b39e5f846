"""Strict, typed loading of the project's TOML files.

Every configuration object is a frozen dataclass.  :func:`build` turns a TOML table into
one, refusing unknown keys, wrong types and values that the class's ``validate`` method
rejects.  Every error names the file and the dotted key, for example::

    sim/arenas/open_field.toml: arena.bumpers[0].height_m must be > 0 (got -0.01)

``--set KEY=VALUE`` overrides are applied to the raw tables before validation, so an
override is checked exactly like a value written in the file.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
import types
import typing
from pathlib import Path
from typing import Any, Iterable

__all__ = [
    "ConfigError",
    "Check",
    "build",
    "load_toml",
    "apply_overrides",
    "to_dict",
]


class ConfigError(ValueError):
    """A configuration value is missing, unknown or out of range.

    ``source`` is the file (and any override) the value came from, ``key`` the dotted key.
    """

    def __init__(self, source: str, key: str, message: str):
        self.source = str(source)
        self.key = key
        self.message = message
        super().__init__(f"{self.source}: {key} {message}" if key else f"{self.source}: {message}")


class Check:
    """Helper handed to ``validate`` methods: raises :class:`ConfigError` with full key names."""

    def __init__(self, source: str, prefix: str):
        self.source = source
        self.prefix = prefix

    def key(self, name: str) -> str:
        return f"{self.prefix}.{name}" if self.prefix else name

    def fail(self, name: str, message: str) -> typing.NoReturn:
        raise ConfigError(self.source, self.key(name), message)

    def that(self, condition: bool, name: str, message: str) -> None:
        if not condition:
            self.fail(name, message)

    def positive(self, obj: Any, *names: str) -> None:
        for name in names:
            value = getattr(obj, name)
            self.that(value > 0, name, f"must be > 0 (got {value!r})")

    def non_negative(self, obj: Any, *names: str) -> None:
        for name in names:
            value = getattr(obj, name)
            self.that(value >= 0, name, f"must be >= 0 (got {value!r})")

    def in_range(self, obj: Any, name: str, lo: float, hi: float) -> None:
        value = getattr(obj, name)
        self.that(lo <= value <= hi, name, f"must be in [{lo}, {hi}] (got {value!r})")


def load_toml(path: str | Path) -> dict:
    """Read a TOML file; a syntax error or a missing file names the file."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(str(path), "", "file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(str(path), "", f"is not valid TOML: {exc}") from None


# --------------------------------------------------------------------------- building


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", str(tp))


def _coerce(value: Any, tp: Any, source: str, key: str) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return _coerce(value, inner, source, key)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ConfigError(source, key, f"must be a table (got {value!r})")
        return build(tp, value, source, key)
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(source, key, f"must be a table (got {value!r})")
        _, item_tp = args
        return {k: _coerce(v, item_tp, source, f"{key}.{k}") for k, v in value.items()}
    if origin in (tuple, list):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(source, key, f"must be an array (got {value!r})")
        item_tp = args[0] if args else Any
        if origin is tuple and len(args) >= 2 and args[1] is not Ellipsis:
            if len(value) != len(args):
                raise ConfigError(source, key, f"must have {len(args)} entries (got {len(value)})")
            return tuple(_coerce(v, t, source, f"{key}[{i}]") for i, (v, t) in enumerate(zip(value, args)))
        return tuple(_coerce(v, item_tp, source, f"{key}[{i}]") for i, v in enumerate(value))
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(source, key, f"must be a number (got {value!r})")
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(source, key, f"must be finite (got {value!r})")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(source, key, f"must be an integer (got {value!r})")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(source, key, f"must be true or false (got {value!r})")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(source, key, f"must be a string (got {value!r})")
        return value
    if tp is Any:
        return value
    raise TypeError(f"unsupported config type {_type_name(tp)} for {key}")


def build(cls: type, data: dict, source: str, prefix: str = ""):
    """Build dataclass ``cls`` from the table ``data``, strictly.

    Unknown keys, missing required keys and wrongly typed values raise
    :class:`ConfigError`; afterwards ``obj.validate(Check)`` checks ranges, if defined.
    """
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    for name in data:
        if name not in fields:
            known = ", ".join(sorted(fields))
            key = f"{prefix}.{name}" if prefix else name
            raise ConfigError(source, key, f"is not a known key (known keys: {known})")
    kwargs = {}
    for name, field in fields.items():
        key = f"{prefix}.{name}" if prefix else name
        if name in data:
            kwargs[name] = _coerce(data[name], hints[name], source, key)
        elif field.default is dataclasses.MISSING and field.default_factory is dataclasses.MISSING:
            raise ConfigError(source, key, "is required")
    obj = cls(**kwargs)
    validate = getattr(obj, "validate", None)
    if validate is not None:
        validate(Check(source, prefix))
    return obj


def to_dict(obj: Any) -> Any:
    """A dataclass config as plain TOML/JSON-compatible data (tuples become lists)."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, dict):
        return {k: to_dict(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_dict(v) for v in obj]
    return obj


# --------------------------------------------------------------------------- overrides

_PART = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)$")


def _parse_key(key: str, source: str) -> list:
    parts: list = []
    for piece in key.split("."):
        m = _PART.match(piece)
        if not m:
            raise ConfigError(source, key, "is not a valid dotted key")
        parts.append(m.group(1))
        parts.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
    return parts


def _parse_value(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text  # a bare word such as `red` is taken as a string


def apply_overrides(raw: dict, overrides: Iterable[str], namespace: str, source: str) -> dict:
    """Apply ``KEY=VALUE`` overrides whose key starts with ``namespace.`` to ``raw``.

    Values are parsed as TOML (``1.5``, ``true``, ``[1, 2]``, ``"red"``); a bare word is a
    string.  Returns a new dict; ``raw`` is left untouched.  Overrides for other
    namespaces are ignored here (they belong to another file).  With ``namespace=""``
    every key addresses ``raw`` from its top level.
    """
    import copy

    out = copy.deepcopy(raw)
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"--set {item}", item, "must have the form KEY=VALUE")
        key, text = item.split("=", 1)
        key = key.strip()
        parts = _parse_key(key, f"--set {item}")
        if namespace:
            if parts[0] != namespace:
                continue
        else:
            parts = [None, *parts]  # a placeholder for the namespace level
        where = f"{source} (with --set {item})"
        node: Any = out
        for depth, part in enumerate(parts[1:-1], start=1):
            node = _descend(node, part, parts, depth, key, where)
        last = parts[-1]
        if isinstance(last, int):
            if not isinstance(node, list) or last >= len(node):
                raise ConfigError(where, key, "indexes past the end of the array")
            node[last] = _parse_value(text)
        else:
            if not isinstance(node, dict):
                raise ConfigError(where, key, "does not name a table entry")
            node[last] = _parse_value(text)
    return out


def _descend(node: Any, part: Any, parts: list, depth: int, key: str, where: str) -> Any:
    if isinstance(part, int):
        if not isinstance(node, list) or part >= len(node):
            raise ConfigError(where, key, "indexes past the end of the array")
        return node[part]
    if not isinstance(node, dict):
        raise ConfigError(where, key, "does not name a table entry")
    if part not in node:
        node[part] = [] if isinstance(parts[depth + 1], int) else {}
    return node[part]
