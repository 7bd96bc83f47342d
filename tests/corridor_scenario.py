"""A scenario written outside tether, as a user would: a corridor between two walls parallel to
the x axis, ``width_m`` apart, between the start and the goal. This one file is the whole of it
(docs/scenarios.md); tests/test_scenario_plugin.py plays it through every way in."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from protocol.scenarios import ScenarioParams
from protocol.world import EpisodeSpec
from sim_server.scenarios.base import Disc, Scenario, Statics, register, statics

WIDTH_RANGE_M = (1.0, 8.0)
"""The corridor is at least two cylinder diameters wide, and its walls stay inside the arena."""
WALL_X_M = (-4.0, 2.0)
"""Where the walls run along x, m: clear of the start region (x < -5.2) and short of the goal's."""
WALL_THICKNESS_M = 0.2


@dataclass(frozen=True)
class CorridorParams(ScenarioParams):
    """How wide the corridor is."""

    name: ClassVar[str] = "corridor"
    width_m: float = 3.0
    """Clear width between the two walls, m."""

    def __post_init__(self) -> None:
        low, high = WIDTH_RANGE_M
        if not low <= self.width_m <= high:
            raise ValueError(f"width_m must be in [{low:g}, {high:g}] m, got {self.width_m}")


@register
class Corridor(Scenario):
    """Two walls centred on y = 0; the seed draws nothing (the cylinder and goal still vary)."""

    params = CorridorParams

    def place(self, spec: EpisodeSpec, rng: np.random.Generator, keep_clear: Disc) -> Statics:
        half_length = (WALL_X_M[1] - WALL_X_M[0]) / 2.0
        centre_x = WALL_X_M[0] + half_length
        offset = spec.params.width_m / 2.0 + WALL_THICKNESS_M / 2.0
        return statics([], [(centre_x, side * offset, half_length, WALL_THICKNESS_M / 2.0, 0.0)
                            for side in (-1.0, 1.0)])

    def state_bounds(self, spec: EpisodeSpec) -> tuple[list[float], list[float]]:
        """The corridor's width."""
        return [WIDTH_RANGE_M[0]], [WIDTH_RANGE_M[1]]

    def state(self, placed: Statics) -> np.ndarray:
        lower, upper = sorted(placed.boxes.tolist(), key=lambda box: box[1])
        return np.array([(upper[1] - upper[3]) - (lower[1] + lower[3])])
