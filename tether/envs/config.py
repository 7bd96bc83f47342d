"""The world an environment runs: the settings a learner would send, as one frozen value.

A learner sends ``WorldSettings`` once (the Welcome) and an ``EpisodeSpec`` per episode
(``protocol/world.py``). An environment of ``tether.envs`` holds both halves here, so the same
values build the same episodes as the simulator process builds from the wire.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from protocol.world import GATE_OPEN_M, EpisodeSpec, Scenario, WorldSettings
from sim_server.layout import make_layout


@dataclass(frozen=True)
class WorldConfig:
    """Scenario, robots and world variants of every episode of an environment."""

    scenario: Scenario = "open"
    """open | cylinders | gate (docs/task.md, Scenarios)."""
    robots: int = 4
    """Robots attached to the cylinder, 1 … 22."""
    obstacles: int = 0
    """cylinders: number of static 0.5 m discs."""
    gate_opening_m: float = GATE_OPEN_M
    """gate: width of the opening, m (4 … 10)."""
    failures: float = 0.0
    """Up to floor(failures · robots) robots fail per episode, each at a tick ~ U[0, 2250)."""
    world: WorldSettings = field(default_factory=WorldSettings)
    """proximity model, goal, reward variant, success radius and time limit (max_ticks)."""

    def __post_init__(self) -> None:
        # refuse at once what the simulator would refuse at the first episode: EpisodeSpec checks
        # every field, make_layout that the robots fit around the cylinder
        make_layout(self.spec(env=0, seed=0), self.world)

    def spec(self, env: int, seed: int) -> EpisodeSpec:
        """The episode of environment ``env`` (a slot of the sim_server VecEnv) with ``seed``."""
        return EpisodeSpec(env=env, seed=seed, robots=self.robots, scenario=self.scenario,
                           obstacles=self.obstacles, gate_opening_m=self.gate_opening_m,
                           failure_max_fraction=self.failures)


def world_config(scenario: Scenario = "open", robots: int = 4, obstacles: int = 0,
                 gate_opening_m: float = GATE_OPEN_M, failures: float = 0.0,
                 max_ticks: int = 4500, world: WorldSettings | None = None) -> WorldConfig:
    """A WorldConfig from the factories' keywords; ``max_ticks`` overrides ``world.max_ticks``."""
    settings = replace(world or WorldSettings(), max_ticks=max_ticks)
    return WorldConfig(scenario=scenario, robots=robots, obstacles=obstacles,
                       gate_opening_m=gate_opening_m, failures=failures, world=settings)
