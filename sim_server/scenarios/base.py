"""What a scenario is, and the registry that finds one by name.

As in VMAS's ``BaseScenario``, the framework owns the episode's lifecycle (seeding, the
cylinder, the goal, the robots, failures, stepping) and a scenario only describes what it adds
to the arena: static discs and boxes, drawn from the episode's generator, and what of them a
centralised critic's global state shows (tether.envs.state). A new scenario is one module, in
this package or anywhere ``TETHER_PLUGINS`` names (docs/scenarios.md): its parameter type, a
``protocol.scenarios.ScenarioParams``, and a ``Scenario`` subclass decorated with ``@register``,
which registers both. Nothing here imports Box2D, so the learner may import a plug-in for its
parameter type.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar, NamedTuple

import numpy as np

from protocol import scenarios as wire
from protocol.world import EpisodeSpec


class Disc(NamedTuple):
    """A circular region of the arena, m."""

    x: float
    y: float
    radius: float


class Statics(NamedTuple):
    """The static obstacles a scenario adds to the arena."""

    discs: np.ndarray
    """(K, 3) float64: centre x, y and radius of each static disc, m."""
    boxes: np.ndarray
    """(B, 5) float64: centre x, y, half width, half height (m) and angle (rad) of each box."""


def statics(discs: list[tuple[float, float, float]], boxes: list[tuple[float, ...]]) -> Statics:
    """Statics from plain lists (either may be empty)."""
    return Statics(np.array(discs, dtype=np.float64).reshape(-1, 3),
                   np.array(boxes, dtype=np.float64).reshape(-1, 5))


class Scenario(ABC):
    """A kind of arena: what stands between the cylinder's start and the goal."""

    params: ClassVar[type[wire.ScenarioParams]]
    """Its parameter type, whose ``name`` an ``EpisodeSpec.scenario`` selects this scenario by;
    ``place`` reads ``spec.params``, one of these."""

    @abstractmethod
    def place(self, spec: EpisodeSpec, rng: np.random.Generator, keep_clear: Disc) -> Statics:
        """Draw this episode's obstacles from ``rng`` (in a fixed order: the layout must be a pure
        function of the seed). Nothing may overlap ``keep_clear``, the cylinder and robots' start.
        """

    def state_bounds(self, spec: EpisodeSpec) -> tuple[list[float], list[float]]:
        """Low and high of each value this scenario adds to the global state: none unless it says."""
        return [], []

    def state(self, placed: Statics) -> np.ndarray:
        """Those values for an episode whose statics were ``placed`` (border walls left out)."""
        return np.empty(0)


SCENARIOS: dict[str, Scenario] = {}
"""Every registered scenario, by name."""


def register(cls: type[Scenario]) -> type[Scenario]:
    """Class decorator: make ``cls`` selectable by its parameter type's name, and register that
    type on the wire's side too unless it is a built-in's (protocol.scenarios holds those)."""
    name = cls.params.name
    if name in SCENARIOS:
        raise ValueError(f"scenario {name!r} is registered twice")
    if name not in wire.REGISTERED:
        wire.register(cls.params)
    elif wire.REGISTERED[name] is not cls.params:
        raise ValueError(f"scenario {name!r} is registered with another parameter type")
    SCENARIOS[name] = cls()
    return cls


def unregister(name: str) -> None:
    """Forget scenario ``name`` on both sides (one registered for one test)."""
    del SCENARIOS[name]
    wire.unregister(name)
