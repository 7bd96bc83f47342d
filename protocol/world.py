"""The experiment-level choices that travel from learner to simulator.

The learner directs the experiment (docs/task.md, The pipeline): it sends ``WorldSettings`` once in
the handshake and one ``EpisodeSpec`` per episode. They live in ``protocol`` because they are wire types; the
physics constants that are not experiment choices (masses, traction) stay in ``sim_server``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

from protocol.scenarios import (  # noqa: F401 (re-exported: the gate's and the discs' limits)
    GATE_MIN_OPENING_M,
    GATE_OPEN_M,
    MAX_OBSTACLES,
    make_params,
    params_type,
)

MAX_ROBOTS_PER_ENV = 64
ATTACH_RADIUS_M = 0.6
"""Distance from the cylinder centre to an attached robot's centre, m (docs/task.md, Robots). A wire fact:
the learner refuses a Step whose live robot is elsewhere (learner/step_checks.py)."""
ROBOT_RADIUS_M = 0.085
"""Foot-bot body radius, m (docs/task.md, Robots): with ``ATTACH_RADIUS_M`` it sets how many
robots fit around the cylinder."""
MAX_ATTACHED_ROBOTS = int(math.pi / math.asin(ROBOT_RADIUS_M / ATTACH_RADIUS_M))
"""Most robots that fit side by side on the 0.6 m attachment circle without overlapping (22).
The simulator refuses an episode with more; the learner's config refuses them when loaded."""
CYLINDER_RADIUS_M = 0.5
"""Radius of the object to carry, m (docs/task.md, The world): how near a wall its centre can
come, which the learner's path distance around walls needs (learner/path_distance.py)."""
WHEEL_SPEED_MAX_CM_S = 10.0
"""The wheels' speed limit, cm/s (docs/task.md, Robots): an observed wheel speed is never beyond it."""


@dataclass(frozen=True)
class WorldSettings:
    """Variants of the world that an experiment may select (docs/task.md, Variants)."""

    proximity: Literal["paper", "original"] = "paper"
    """paper: 2 m rays, exponential fade; original: 1 m rays, reading exp(-d)."""
    goal: Literal["random", "fixed"] = "random"
    """random: goal drawn per episode; fixed: goal at (4.5, 0) as the original setup."""
    proximity_penalty: Literal["paper", "original"] = "paper"
    """paper: reward subtracts mean(p); original: subtracts 0.1 * sum(p)."""
    success_radius_m: float = 2.0
    """Episode succeeds when the cylinder centre is closer than this to the goal."""
    max_ticks: int = 4500
    """Time limit in control ticks (0.1 s each); reaching it is a truncation."""

    def __post_init__(self) -> None:
        if not 0.0 < self.success_radius_m < 20.0:
            raise ValueError(f"success_radius_m must be in (0, 20) m, got {self.success_radius_m}")
        if not 1 <= self.max_ticks <= 1_000_000:
            raise ValueError(f"max_ticks must be in [1, 1000000], got {self.max_ticks}")


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode for one environment: its layout is a pure function of these fields. The one
    description of an episode: the learner's director, the environments and both codecs build it."""

    env: int
    """Index of the environment inside the simulator process, 0 … n_envs-1."""
    seed: int
    """Episode seed, 0 … 2**63-1: cylinder, goal, attachment offset, obstacles, failures."""
    robots: int
    """Number of robots attached to the cylinder."""
    scenario: str = "open"
    """A registered scenario's name (protocol.scenarios)."""
    params: Any = field(default_factory=dict)
    """Its parameters: its ``ScenarioParams``, or a mapping of them that becomes one (unset keys
    take their defaults)."""
    failure_max_fraction: float = 0.0
    """Up to floor(fraction * robots) robots fail at a tick ~ U[0, 2250)."""

    def __post_init__(self) -> None:
        kind = params_type(self.scenario)
        if isinstance(self.params, Mapping):
            object.__setattr__(self, "params", make_params(self.scenario, self.params))
        elif type(self.params) is not kind:
            raise ValueError(f"params: expected {kind.__name__} for scenario {self.scenario}, got "
                             f"{type(self.params).__name__}")
        if not 0 <= self.env < 65536:
            raise ValueError(f"env must be in [0, 65535], got {self.env}")
        if not 0 <= self.seed < 2**63:
            raise ValueError(f"seed must be in [0, 2**63), got {self.seed}")
        if not 1 <= self.robots <= MAX_ROBOTS_PER_ENV:
            raise ValueError(f"robots must be in [1, {MAX_ROBOTS_PER_ENV}], got {self.robots}")
        if not 0.0 <= self.failure_max_fraction <= 1.0:
            raise ValueError(
                f"failure_max_fraction must be in [0, 1], got {self.failure_max_fraction}"
            )
