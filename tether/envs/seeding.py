"""Episode seeds of one world: the seed given to ``reset``, then a stream drawn from it.

``reset(seed=s)`` runs the episode whose ``EpisodeSpec.seed`` is ``s`` itself, so an episode
of these environments is the episode a learner would start with that seed; later episodes
(``reset()`` without a seed, or an autoreset) take their seeds from ``default_rng(s)``. Before
any seed is given the stream is unseeded (OS entropy), as Gymnasium does.
"""

from __future__ import annotations

import numpy as np

SEED_END = 2**63
"""Episode seeds lie in [0, 2**63) (``protocol.world.EpisodeSpec``)."""


class EpisodeSeeds:
    """The seed of each next episode of one world."""

    def __init__(self) -> None:
        self._rng: np.random.Generator | None = None

    def next(self, seed: int | None = None) -> int:
        """``seed`` itself (and the stream restarts from it), else the stream's next draw."""
        if seed is not None:
            seed = int(seed)
            if not 0 <= seed < SEED_END:
                raise ValueError(f"seed must be in [0, 2**63), got {seed}")
            self._rng = np.random.default_rng(seed)
            return seed
        if self._rng is None:
            self._rng = np.random.default_rng()
        return int(self._rng.integers(0, SEED_END))
