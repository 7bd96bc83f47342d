"""Scenario names and their parameter types: what the wire and the configs know of a scenario.

A scenario is a plug-in, one module that registers two things: its parameter type here, and its
layout with the simulator (``sim_server.scenarios.register`` does both). This half is free of
Box2D and torch, so the codecs, the learner's config and the command lines can check a name and
its parameters without the simulator. The built-ins' parameter types live here because version 1
of the wire spells them as keys of its own (docs/protocol.md); a plug-in's live in its module.

Every process imports the modules named in ``TETHER_PLUGINS`` (comma-separated module paths) the
first time it looks a scenario up, so one variable reaches the learner, the simulators and the
processes they start, which inherit it (docs/scenarios.md).
"""

from __future__ import annotations

import dataclasses
import importlib
import os
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, ClassVar, TypeVar

PLUGINS_ENV = "TETHER_PLUGINS"
"""Environment variable: modules to import before any scenario is looked up."""
GATE_MIN_OPENING_M = 4.0
"""Smallest gate opening, four cylinder diameters (docs/task.md, Scenarios)."""
GATE_OPEN_M = 10.0
"""An opening this wide spans the whole arena height: no wall in effect."""
MAX_OBSTACLES = 64


@dataclass(frozen=True)
class ScenarioParams:
    """Base of a scenario's parameters: a frozen dataclass whose fields are numbers, each with a
    default and a docstring, checked in ``__post_init__`` (a ValueError naming the key and the
    range). A field's name is unique among scenarios: the config, the command line and the
    environments take it as a plain key."""

    name: ClassVar[str]
    """The scenario these parameters are of."""

    def tag(self) -> str:
        """A short name of the setting, for study point names: the scenario's, then each value."""
        return "-".join([self.name, *(f"{k}{v:g}" for k, v in dataclasses.asdict(self).items())])

    def words(self) -> str:
        """The setting in words, for reports."""
        values = ", ".join(f"{k} {v:g}" for k, v in dataclasses.asdict(self).items())
        return f"the {self.name} scenario" + (f" ({values})" if values else "")


P = TypeVar("P", bound=type[ScenarioParams])
_REGISTERED: dict[str, type[ScenarioParams]] = {}
REGISTERED: Mapping[str, type[ScenarioParams]] = MappingProxyType(_REGISTERED)
"""The parameter types registered so far, by scenario name (no plug-in loaded for it)."""
_loaded: set[str] = set()


def register(params: P) -> P:
    """Class decorator: make ``params.name`` a scenario with these parameters."""
    if not (dataclasses.is_dataclass(params) and issubclass(params, ScenarioParams)):
        raise TypeError(f"{params.__name__} must be a dataclass subclassing ScenarioParams")
    if params.name in _REGISTERED:
        raise ValueError(f"scenario {params.name!r} is registered twice")
    _REGISTERED[params.name] = params
    return params


def unregister(name: str) -> None:
    """Forget scenario ``name`` (one registered for one test)."""
    del _REGISTERED[name]


class PluginError(ImportError):
    """A module ``TETHER_PLUGINS`` names that does not import."""


def load_plugins() -> None:
    """Import the modules ``TETHER_PLUGINS`` names (once each): they register their scenarios."""
    for module in filter(None, (m.strip() for m in os.environ.get(PLUGINS_ENV, "").split(","))):
        if module not in _loaded:
            _loaded.add(module)
            try:
                importlib.import_module(module)
            except ImportError as err:
                raise PluginError(f"{PLUGINS_ENV}: cannot import {module}: {err}") from err


def names() -> tuple[str, ...]:
    """Every scenario's name, the built-ins first."""
    load_plugins()
    return tuple(_REGISTERED)


def params_type(name: str) -> type[ScenarioParams]:
    """The parameter type of scenario ``name``; a ValueError naming the known ones otherwise."""
    if type(name) is str and name not in _REGISTERED:
        load_plugins()
    if type(name) is not str or name not in _REGISTERED:
        raise ValueError(f"scenario: {name!r} is not one of {', '.join(map(repr, _REGISTERED))}")
    return _REGISTERED[name]


def make_params(name: str, values: Mapping[str, Any]) -> ScenarioParams:
    """Scenario ``name``'s parameters from plain data (a config's, the wire's): an unknown key, a
    value that is no number or one out of range is a ValueError that names the key."""
    kind = params_type(name)
    integer = {f.name: f.type in (int, "int") for f in dataclasses.fields(kind)}
    checked = {}
    for key, value in values.items():
        if key not in integer:
            raise ValueError(f"{key}: unknown parameter of scenario {name} "
                             f"(allowed: {', '.join(integer) or 'none'})")
        if type(value) not in ((int,) if integer[key] else (int, float)):
            raise ValueError(f"{key}: expected {'an integer' if integer[key] else 'a number'}, "
                             f"got {value!r}")
        checked[key] = value if integer[key] else float(value)
    return kind(**checked)


FLAT_KEYS = {"obstacles": "cylinders", "gate_opening_m": "gate"}
"""Built-in parameters that configs, version 1 of the wire and study files spell as keys beside
the scenario's name (their first spelling), and the scenario each belongs to."""


def from_flat(name: str, flat: Mapping[str, Any], params: Mapping[str, Any]) -> ScenarioParams:
    """Scenario ``name``'s parameters from the flat keys of ``flat`` that are its own, then
    ``params``. A flat key of another scenario is checked as that scenario's and not used (the
    open arena ignores a gate's width, as it always has); one set both ways is refused."""
    own = {}
    for key, owner in FLAT_KEYS.items():
        if key in flat:
            if owner != name:
                make_params(owner, {key: flat[key]})
            elif key in params:
                raise ValueError(f"{key}: set twice, as a key of its own and among the parameters")
            else:
                own[key] = flat[key]
    return make_params(name, {**own, **params})


def flat_values(params: ScenarioParams) -> dict[str, Any]:
    """Every flat key's value for ``params``: its own, the others' defaults."""
    return {key: getattr(params, key, _default(owner, key)) for key, owner in FLAT_KEYS.items()}


def other_values(params: ScenarioParams) -> dict[str, Any]:
    """The values of ``params`` that no flat key spells (a plug-in's)."""
    return {k: v for k, v in dataclasses.asdict(params).items() if k not in FLAT_KEYS}


def _default(owner: str, key: str) -> Any:
    return getattr(_REGISTERED[owner](), key)


@register
@dataclass(frozen=True)
class OpenParams(ScenarioParams):
    """The open arena has none."""

    name: ClassVar[str] = "open"

    def tag(self) -> str:
        return "open"

    def words(self) -> str:
        return "open arena"


@register
@dataclass(frozen=True)
class CylindersParams(ScenarioParams):
    """Static 0.5 m discs between the start and the goal (docs/task.md, Scenarios: cylinders(k))."""

    name: ClassVar[str] = "cylinders"
    obstacles: int = 0
    """Number of discs, 0 … 64."""

    def __post_init__(self) -> None:
        if not 0 <= self.obstacles <= MAX_OBSTACLES:
            raise ValueError(f"obstacles must be in [0, {MAX_OBSTACLES}], got {self.obstacles}")

    def tag(self) -> str:
        return f"cyl{self.obstacles}"

    def words(self) -> str:
        return f"{self.obstacles} cylinder obstacle{'s' if self.obstacles != 1 else ''}"


@register
@dataclass(frozen=True)
class GateParams(ScenarioParams):
    """A wall across the arena with one opening (docs/task.md, Scenarios: gate(opening))."""

    name: ClassVar[str] = "gate"
    gate_opening_m: float = GATE_OPEN_M
    """Width of the opening, m, 4 … 10 (10 spans the arena: no wall)."""

    def __post_init__(self) -> None:
        if not GATE_MIN_OPENING_M <= self.gate_opening_m <= GATE_OPEN_M:
            raise ValueError(f"gate_opening_m must be in [{GATE_MIN_OPENING_M:g}, {GATE_OPEN_M:g}] m, "
                             f"got {self.gate_opening_m}")

    def tag(self) -> str:
        return f"gate{self.gate_opening_m:g}"

    def words(self) -> str:
        return f"a gate {self.gate_opening_m:g} m wide"
