"""The open arena: nothing but the border walls (docs/task.md, Scenarios)."""

from __future__ import annotations

import numpy as np

from protocol.scenarios import OpenParams
from protocol.world import EpisodeSpec
from sim_server.scenarios.base import Disc, Scenario, Statics, register, statics


@register
class Open(Scenario):
    """No obstacles, no parameters."""

    params = OpenParams

    def place(self, spec: EpisodeSpec, rng: np.random.Generator, keep_clear: Disc) -> Statics:
        return statics([], [])
