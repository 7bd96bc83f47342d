"""Strict mapping of plain data (YAML, msgpack maps) onto frozen dataclasses.

Both processes read untrusted plain data: a user's YAML and the settings that travel in a
handshake. One loader serves both, and it refuses what it does not understand: an unknown key,
a missing required key, a value of the wrong type or outside a ``Literal``'s choices is a
``SchemaError`` that names the dotted path of the key and what was allowed.
"""

from __future__ import annotations

import dataclasses
import functools
import types
import typing
from collections.abc import Mapping
from typing import Any, Literal, TypeVar, get_args, get_origin, get_type_hints

T = TypeVar("T")


class SchemaError(ValueError):
    """Plain data that does not fit its dataclass; the message names the key."""


def from_dict(cls: type[T], data: Any, path: str = "") -> T:
    """Build dataclass ``cls`` from ``data``, checking every key and value."""
    if not isinstance(data, Mapping):
        raise SchemaError(f"{path or cls.__name__}: expected a mapping, got {_kind(data)}")
    hints, fields = _layout(cls)
    unknown = sorted(set(map(str, data)) - set(fields))
    if unknown:
        allowed = ", ".join(sorted(fields))
        raise SchemaError(f"{_join(path, unknown[0])}: unknown key (allowed: {allowed})")
    values = {}
    for name, field in fields.items():
        key = _join(path, name)
        if name in data:
            values[name] = _convert(hints[name], data[name], key)
        elif field.default is dataclasses.MISSING and field.default_factory is dataclasses.MISSING:
            raise SchemaError(f"{key}: required key is missing")
    try:
        return cls(**values)
    except (ValueError, TypeError) as err:
        raise SchemaError(f"{path or cls.__name__}: {err}") from None


@functools.cache
def _layout(cls: type) -> tuple[dict[str, Any], dict[str, dataclasses.Field]]:
    """Type hints and init fields of ``cls``; resolving hints is slow, and this runs per message."""
    return get_type_hints(cls), {f.name: f for f in dataclasses.fields(cls) if f.init}


def to_dict(obj: Any) -> Any:
    """Plain-data form of a dataclass tree (tuples become lists), for YAML and msgpack."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, tuple | list):
        return [to_dict(v) for v in obj]
    return obj


def _convert(hint: Any, value: Any, key: str) -> Any:
    origin = get_origin(hint)
    if dataclasses.is_dataclass(hint):
        return from_dict(hint, value, key)
    if origin is Literal:
        choices = get_args(hint)
        if value not in choices or type(value) is not type(choices[0]):
            allowed = ", ".join(repr(c) for c in choices)
            raise SchemaError(f"{key}: {value!r} is not one of {allowed}")
        return value
    if origin in (typing.Union, types.UnionType):
        for option in get_args(hint):
            if option is type(None) and value is None:
                return None
        options = [o for o in get_args(hint) if o is not type(None)]
        errors = []
        for option in options:
            try:
                return _convert(option, value, key)
            except SchemaError as err:
                errors.append(str(err))
        raise SchemaError(errors[0])
    if origin is dict:
        if not isinstance(value, Mapping) or not all(isinstance(k, str) for k in value):
            raise SchemaError(f"{key}: expected a mapping with string keys, got {_kind(value)}")
        return dict(value)
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise SchemaError(f"{key}: expected a list, got {_kind(value)}")
        args = get_args(hint)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v, f"{key}[{i}]") for i, v in enumerate(value))
        if len(args) != len(value):
            raise SchemaError(f"{key}: expected {len(args)} values, got {len(value)}")
        return tuple(_convert(a, v, f"{key}[{i}]") for i, (a, v) in enumerate(zip(args, value, strict=True)))
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise SchemaError(f"{key}: expected a number, got {_kind(value)}")
        return float(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise SchemaError(f"{key}: expected an integer, got {_kind(value)}")
        return value
    if hint in (str, bool):
        if type(value) is not hint:
            raise SchemaError(f"{key}: expected {hint.__name__}, got {_kind(value)}")
        return value
    if hint is Any:
        return value
    raise TypeError(f"{key}: schema type {hint!r} is not supported")


def _join(path: str, name: str) -> str:
    return f"{path}.{name}" if path else name


def _kind(value: Any) -> str:
    """A short description; never the repr of a huge hostile value."""
    text = repr(value) if isinstance(value, int | float | bool | str | None) else "..."
    return f"{type(value).__name__} {text[:60]}"
