"""Static cylinders between the start and the goal (docs/task.md, Scenarios: cylinders(k))."""

from __future__ import annotations

import math

import numpy as np

from protocol.scenarios import CylindersParams
from protocol.world import EpisodeSpec
from sim_server.physics import ARENA_HALF_LENGTH_M, ARENA_HALF_WIDTH_M
from sim_server.scenarios.base import Disc, Scenario, Statics, register, statics

OBSTACLE_RADIUS_M = 0.5
"""Radius of each static disc, m (docs/task.md, Scenarios)."""
OBSTACLE_X_RANGE_M = (-5.0, 0.0)
"""Disc centres x ~ U[-5, 0], m: between the start region and the goal (docs/task.md, Scenarios)."""
OBSTACLE_Y_RANGE_M = (-4.115, 4.115)
"""Disc centres y ~ U[-4.115, 4.115], m (docs/task.md, Scenarios)."""


@register
class Cylinders(Scenario):
    """``spec.params.obstacles`` static discs; they may overlap each other and form non-convex traps.

    A disc drawn over the start footprint (possible only when both the cylinder and the disc
    are drawn at the near ends of their ranges) is drawn again, so that no episode starts with
    bodies inside each other; discs that overlap each other are kept, as docs/task.md (Scenarios) allows.
    """

    params = CylindersParams

    def place(self, spec: EpisodeSpec, rng: np.random.Generator, keep_clear: Disc) -> Statics:
        discs = []
        while len(discs) < spec.params.obstacles:
            x = rng.uniform(*OBSTACLE_X_RANGE_M)
            y = rng.uniform(*OBSTACLE_Y_RANGE_M)
            if math.hypot(x - keep_clear.x, y - keep_clear.y) >= keep_clear.radius + OBSTACLE_RADIUS_M:
                discs.append((x, y, OBSTACLE_RADIUS_M))
        return statics(discs, [])

    def state_bounds(self, spec: EpisodeSpec) -> tuple[list[float], list[float]]:
        """Each disc's centre x, y (its radius is always the same)."""
        return ([-ARENA_HALF_LENGTH_M, -ARENA_HALF_WIDTH_M] * spec.params.obstacles,
                [ARENA_HALF_LENGTH_M, ARENA_HALF_WIDTH_M] * spec.params.obstacles)

    def state(self, placed: Statics) -> np.ndarray:
        return placed.discs[:, :2].reshape(-1)
