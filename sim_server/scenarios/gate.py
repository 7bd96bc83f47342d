"""A wall across the arena with one opening (docs/task.md, Scenarios: gate(opening))."""

from __future__ import annotations

import math

import numpy as np

from protocol.scenarios import GateParams
from protocol.world import EpisodeSpec
from sim_server.physics import ARENA_HALF_LENGTH_M, ARENA_HALF_WIDTH_M
from sim_server.scenarios.base import Disc, Scenario, Statics, register, statics

GATE_THICKNESS_M = 0.5
"""Thickness of the gate wall along x, m (docs/task.md, Scenarios)."""
GATE_X_RANGE_M = (-5.0, 0.0)
"""The wall's centre line x ~ U[-5, 0], m (docs/task.md, Scenarios)."""


@register
class Gate(Scenario):
    """A 0.5 m wall spanning the arena's height at x ~ U[-5, 0], with one opening of width
    ``spec.params.gate_opening_m`` centred at y ~ U[-5 + w/2, 5 - w/2].

    The wall is one box below the opening and one above it (a box of zero height is left out,
    so a 10 m opening is no wall at all). Heights are measured on the arena's outer border, as
    docs/task.md does, so an opening against the border loses the border wall's 0.1 m. A wall drawn
    over the start footprint (possible only near x = -5) is drawn again.
    """

    params = GateParams

    def place(self, spec: EpisodeSpec, rng: np.random.Generator, keep_clear: Disc) -> Statics:
        half_thickness = GATE_THICKNESS_M / 2.0
        x = rng.uniform(*GATE_X_RANGE_M)
        while x - half_thickness < keep_clear.x + keep_clear.radius:
            x = rng.uniform(*GATE_X_RANGE_M)
        half_opening = spec.params.gate_opening_m / 2.0
        centre = rng.uniform(-ARENA_HALF_WIDTH_M + half_opening, ARENA_HALF_WIDTH_M - half_opening)
        spans = [(-ARENA_HALF_WIDTH_M, centre - half_opening),
                 (centre + half_opening, ARENA_HALF_WIDTH_M)]
        boxes = [(x, (low + high) / 2.0, half_thickness, (high - low) / 2.0, 0.0)
                 for low, high in spans if high > low]
        return statics([], boxes)

    def state_bounds(self, spec: EpisodeSpec) -> tuple[list[float], list[float]]:
        """The wall's centre x, the opening's lower and upper edge y; a 10 m gate has no wall, so
        its x reads 0 and the opening spans the arena."""
        return ([-ARENA_HALF_LENGTH_M, -ARENA_HALF_WIDTH_M, -ARENA_HALF_WIDTH_M],
                [ARENA_HALF_LENGTH_M, ARENA_HALF_WIDTH_M, ARENA_HALF_WIDTH_M])

    def state(self, placed: Statics) -> np.ndarray:
        """From the boxes: one below the opening (it starts at the arena's lower border), one
        above it; either may be absent."""
        low, high, x = -ARENA_HALF_WIDTH_M, ARENA_HALF_WIDTH_M, 0.0
        for cx, cy, _, half_h, _ in placed.boxes.tolist():
            x = cx
            if math.isclose(cy - half_h, -ARENA_HALF_WIDTH_M, abs_tol=1e-4):
                low = cy + half_h
            else:
                high = cy - half_h
        return np.array([x, low, high])
