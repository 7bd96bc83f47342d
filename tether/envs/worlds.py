"""The sim_server VecEnv driven in-process: what a learner does over the wire, minus the wire.

``sim_server.client`` answers each Act with ``VecEnv.apply(act)``; so does this, with no socket
in between, so the worlds, observations and rewards are those of a simulator process given the
same settings, episode specs and actions. It also keeps what a Step lists only when an episode
starts (its obstacles and walls), for ``state()`` and rendering.
"""

from __future__ import annotations

import numpy as np

from protocol.messages import Act, Step
from sim_server.vec_env import VecEnv
from tether.envs.config import WorldConfig

BORDER_WALL_COUNT = 4
"""A Step lists an episode's walls as the four border walls, then the scenario's boxes."""


class Worlds:
    """``n`` worlds of one config, stepped together by one VecEnv."""

    def __init__(self, config: WorldConfig, n: int) -> None:
        self.config = config
        self.n = n
        self.vec = VecEnv(n, config.world)
        self.last: Step = self.vec.initial()
        self.discs = [np.zeros((0, 3), np.float32)] * n
        """(K, 3) static discs x, y, radius of each world's episode, m."""
        self.boxes = [np.zeros((0, 5), np.float32)] * n
        """(B, 5) the scenario's boxes of each world's episode (border walls left out)."""
        self.walls = [np.zeros((0, 5), np.float32)] * n
        """(W, 5) every wall of each world's episode, border walls first."""

    def start(self, seeds: dict[int, int]) -> Step:
        """Drop every episode and start one in each world named in ``seeds`` (world -> seed)."""
        self.last = self.vec.initial()
        return self.advance(np.zeros((0, 2), np.float32), seeds)

    def advance(self, deltas: np.ndarray, resets: dict[int, int]) -> Step:
        """One tick: (R, 2) wheel changes for the rows of the last Step; the worlds named in
        ``resets`` start the episode of that seed instead (their rows' changes are void)."""
        specs = tuple(self.config.spec(env=world, seed=seed) for world, seed in sorted(resets.items()))
        step = self.vec.apply(Act(seq=self.last.seq, actions=deltas, resets=specs))
        if specs:
            self._keep_statics(step)
        self.last = step
        return step

    def _keep_statics(self, step: Step) -> None:
        discs = np.split(step.obstacles, np.cumsum(step.obstacle_counts)[:-1])
        walls = np.split(step.walls, np.cumsum(step.wall_counts)[:-1])
        for world in np.flatnonzero(step.wall_counts).tolist():  # every new episode lists walls
            self.discs[world] = discs[world]
            self.walls[world] = walls[world]
            self.boxes[world] = walls[world][BORDER_WALL_COUNT:]

    def rows(self, world: int) -> slice:
        """The rows of ``world`` in the last Step's per-robot arrays."""
        starts = np.concatenate([[0], np.cumsum(self.last.robots)])
        return slice(int(starts[world]), int(starts[world + 1]))
