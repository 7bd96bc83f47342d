"""The world an environment runs: the settings a learner would send, as one frozen value.

A learner sends ``WorldSettings`` once (the Welcome) and an ``EpisodeSpec`` per episode
(``protocol/world.py``). An environment of ``tether.envs`` holds both halves here, so the same
values build the same episodes as the simulator process builds from the wire.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

from protocol.scenarios import FLAT_KEYS, from_flat
from protocol.world import EpisodeSpec, WorldSettings
from sim_server.layout import make_layout


@dataclass(frozen=True)
class WorldConfig:
    """Scenario, robots and world variants of every episode of an environment."""

    scenario: str = "open"
    """open | cylinders | gate (docs/task.md, Scenarios), or a plug-in's (docs/scenarios.md)."""
    robots: int = 4
    """Robots attached to the cylinder, 1 … 22."""
    params: Any = field(default_factory=dict)
    """The scenario's parameters (``EpisodeSpec.params``): obstacles for cylinders, gate_opening_m
    for the gate, a plug-in's own."""
    failures: float = 0.0
    """Up to floor(failures · robots) robots fail per episode, each at a tick ~ U[0, 2250)."""
    world: WorldSettings = field(default_factory=WorldSettings)
    """proximity model, goal, reward variant, success radius and time limit (max_ticks)."""

    def __post_init__(self) -> None:
        # refuse at once what the simulator would refuse at the first episode: EpisodeSpec checks
        # every field, make_layout that the robots fit around the cylinder
        first = self.spec(env=0, seed=0)
        object.__setattr__(self, "params", first.params)
        make_layout(first, self.world)

    def spec(self, env: int, seed: int) -> EpisodeSpec:
        """The episode of environment ``env`` (a slot of the sim_server VecEnv) with ``seed``."""
        return EpisodeSpec(env=env, seed=seed, robots=self.robots, scenario=self.scenario,
                           params=self.params, failure_max_fraction=self.failures)


def world_config(scenario: str = "open", robots: int = 4, failures: float = 0.0,
                 max_ticks: int = 4500, world: WorldSettings | None = None,
                 **params: Any) -> WorldConfig:
    """A WorldConfig from the factories' keywords; ``max_ticks`` overrides ``world.max_ticks``.
    ``params`` are the scenario's; a built-in's keyword of another scenario is checked and not
    used, as a config's is (``protocol.scenarios.from_flat``)."""
    settings = replace(world or WorldSettings(), max_ticks=max_ticks)
    flat = {key: params.pop(key) for key in FLAT_KEYS if key in params}
    return WorldConfig(scenario=scenario, robots=robots, params=from_flat(scenario, flat, params),
                       failures=failures, world=settings)
