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
from collections.abc import Callable, Mapping
from typing import Any, Literal, TypeVar, get_args, get_origin, get_type_hints

T = TypeVar("T")


class SchemaError(ValueError):
    """Plain data that does not fit its dataclass; the message names the key."""


def from_dict(cls: type[T], data: Any, path: str = "") -> T:
    """Build dataclass ``cls`` from ``data``, checking every key and value."""
    if not isinstance(data, Mapping):
        raise SchemaError(f"{path or cls.__name__}: expected a mapping, got {_kind(data)}")
    names, fields = _layout(cls)
    if not data.keys() <= names:
        unknown = sorted(set(map(str, data)) - names)
        if unknown:
            allowed = ", ".join(sorted(names))
            raise SchemaError(f"{_join(path, unknown[0])}: unknown key (allowed: {allowed})")
    values = {}
    for name, convert, required in fields:
        if name in data:
            values[name] = convert(data[name], f"{path}.{name}" if path else name)
        elif required:
            raise SchemaError(f"{_join(path, name)}: required key is missing")
    try:
        return cls(**values)
    except (ValueError, TypeError) as err:
        raise SchemaError(f"{path or cls.__name__}: {err}") from None


Converter = Callable[[Any, str], Any]
"""Checks and converts one value; the ``str`` is its dotted key, for the error message."""


@functools.cache
def _layout(cls: type) -> tuple[frozenset[str], tuple[tuple[str, Converter, bool], ...]]:
    """The init field names of ``cls``, and each with its converter and whether it is required.

    Resolving type hints and walking them costs tens of µs a dataclass, and this runs per
    message (every ``EpisodeSpec`` of an ``Act``), so it is done once per class: each field's
    hint is compiled into a converter.
    """
    hints = get_type_hints(cls)
    fields = [f for f in dataclasses.fields(cls) if f.init]
    layout = tuple(
        (f.name, _converter(hints[f.name]),
         f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING)
        for f in fields
    )
    return frozenset(f.name for f in fields), layout


def to_dict(obj: Any) -> Any:
    """Plain-data form of a dataclass tree (tuples become lists), for YAML and msgpack."""
    names = _field_names(type(obj))
    if names is not None:
        return {name: to_dict(getattr(obj, name)) for name in names}
    if isinstance(obj, tuple | list):
        return [to_dict(v) for v in obj]
    return obj


@functools.cache
def _field_names(cls: type) -> tuple[str, ...] | None:
    """The field names of dataclass ``cls``; None if ``cls`` is not one."""
    return tuple(f.name for f in dataclasses.fields(cls)) if dataclasses.is_dataclass(cls) else None


def _converter(hint: Any) -> Converter:
    """The converter for values of type ``hint``: one closure per kind of hint."""
    origin = get_origin(hint)
    if dataclasses.is_dataclass(hint):
        return functools.partial(from_dict, hint)
    if origin is Literal:
        return _literal(get_args(hint))
    if origin in (typing.Union, types.UnionType):
        return _union(get_args(hint))
    if origin is dict:
        return _mapping
    if origin is tuple:
        args = get_args(hint)
        if len(args) == 2 and args[1] is Ellipsis:
            return _homogeneous_tuple(_converter(args[0]))
        return _fixed_tuple(tuple(map(_converter, args)))
    for kind, convert in _PLAIN:
        if hint is kind:
            return convert
    return _unsupported(hint)


def _literal(choices: tuple[Any, ...]) -> Converter:
    allowed = ", ".join(repr(c) for c in choices)

    def literal(value: Any, key: str) -> Any:
        if value not in choices or type(value) is not type(choices[0]):
            raise SchemaError(f"{key}: {value!r} is not one of {allowed}")
        return value

    return literal


def _union(args: tuple[Any, ...]) -> Converter:
    nullable = type(None) in args
    options = tuple(_converter(o) for o in args if o is not type(None))

    def union(value: Any, key: str) -> Any:
        if nullable and value is None:
            return None
        if len(options) == 1:  # an optional value: its own error names the key
            return options[0](value, key)
        errors = []
        for option in options:
            try:
                return option(value, key)
            except SchemaError as err:
                errors.append(str(err).removeprefix(f"{key}: "))
        raise SchemaError(f"{key}: " + "; or ".join(errors))

    return union


def _mapping(value: Any, key: str) -> dict:
    if not isinstance(value, Mapping) or not all(isinstance(k, str) for k in value):
        raise SchemaError(f"{key}: expected a mapping with string keys, got {_kind(value)}")
    return dict(value)


def _homogeneous_tuple(item: Converter) -> Converter:
    def homogeneous(value: Any, key: str) -> tuple:
        if not isinstance(value, list | tuple):
            raise SchemaError(f"{key}: expected a list, got {_kind(value)}")
        return tuple(item(v, f"{key}[{i}]") for i, v in enumerate(value))

    return homogeneous


def _fixed_tuple(items: tuple[Converter, ...]) -> Converter:
    def fixed(value: Any, key: str) -> tuple:
        if not isinstance(value, list | tuple):
            raise SchemaError(f"{key}: expected a list, got {_kind(value)}")
        if len(items) != len(value):
            raise SchemaError(f"{key}: expected {len(items)} values, got {len(value)}")
        return tuple(c(v, f"{key}[{i}]") for i, (c, v) in enumerate(zip(items, value, strict=True)))

    return fixed


def _number(value: Any, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise SchemaError(f"{key}: expected a number, got {_kind(value)}")
    return float(value)


def _integer(value: Any, key: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise SchemaError(f"{key}: expected an integer, got {_kind(value)}")
    return value


def _exactly(kind: type) -> Converter:
    def exactly(value: Any, key: str) -> Any:
        if type(value) is not kind:
            raise SchemaError(f"{key}: expected {kind.__name__}, got {_kind(value)}")
        return value

    return exactly


def _anything(value: Any, key: str) -> Any:
    return value


def _unsupported(hint: Any) -> Converter:
    """A hint no converter exists for: refused when a value of it is read, as it always was."""

    def unsupported(value: Any, key: str) -> Any:
        raise TypeError(f"{key}: schema type {hint!r} is not supported")

    return unsupported


_PLAIN: tuple[tuple[Any, Converter], ...] = (
    (float, _number), (int, _integer), (str, _exactly(str)), (bool, _exactly(bool)), (Any, _anything)
)


def _join(path: str, name: str) -> str:
    return f"{path}.{name}" if path else name


def _kind(value: Any) -> str:
    """A short description; never the repr of a huge hostile value."""
    text = repr(value) if isinstance(value, int | float | bool | str | None) else "..."
    return f"{type(value).__name__} {text[:60]}"
