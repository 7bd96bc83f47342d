"""Many worlds as one Gymnasium ``VectorEnv`` of robots, for one policy shared by all robots.

Slot ``k`` of the vector is robot ``k % robots`` of world ``k // robots``: ``num_envs =
worlds × robots``, and the rows are exactly the rows of the Steps a simulator process with
``worlds`` environments sends. All worlds tick together in one ``sim_server`` VecEnv (batched
sensing, observation and reward), one tick per ``step``.

Autoreset: ``AutoresetMode.NEXT_STEP`` (Gymnasium 1.x's default). The step in which a world
ends returns its final observations with ``terminated`` (cylinder at the goal) or ``truncated``
(time limit) set for its robots; the next step starts that world's next episode instead of
applying its robots' actions, and returns their first observations with reward 0 and both
flags False. So a transition ``(obs[t], action[t], reward[t+1], obs[t+1])`` is real unless
slot's flags were set at step ``t``.

A failed robot: its slot reports ``terminated`` True, with its reward of that tick, at the step
that first reports it dead (``infos["failed"]`` True there), and keeps reporting ``terminated``
True with reward 0 every step until its world's episode ends; then it takes part in the next
episode like every other slot. Its observations are still the simulator's (of the passive
body), and its actions are ignored. The NEXT_STEP rule above therefore skips its dead steps by
itself; the learner of ``tether run`` also drops the failure step (``infos["failed"]``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from protocol.actions import ActionScale
from protocol.messages import EnvStatus
from tether.envs.config import WorldConfig
from tether.envs.render import draw_frame
from tether.envs.seeding import EpisodeSeeds
from tether.envs.spaces import ActionDecoder, observation_space
from tether.envs.worlds import Worlds

RENDER_MODES = ("rgb_array",)
INFO_KEYS = ("world", "tick", "episode_seed", "success", "alive", "failed")


class TetherVectorEnv(VectorEnv):
    """See the module docstring; build one with ``tether.envs.vector_env``."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": list(RENDER_MODES),
                "render_fps": 10}

    def __init__(self, config: WorldConfig, worlds: int, continuous: bool = False,
                 action_scale: ActionScale = "paper", render_mode: str | None = None) -> None:
        if worlds < 1:
            raise ValueError(f"worlds must be at least 1, got {worlds}")
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode must be one of {RENDER_MODES} or None, got {render_mode!r}")
        self.config = config
        self.worlds = worlds
        self.robots = config.robots
        self.num_envs = worlds * config.robots
        self.render_mode = render_mode
        self._decoder = ActionDecoder(continuous, action_scale)
        self.single_observation_space = observation_space()
        self.single_action_space = self._decoder.new_space()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._worlds = Worlds(config, worlds)
        self._seeds = [EpisodeSeeds() for _ in range(worlds)]
        self._world_of = np.repeat(np.arange(worlds), config.robots)
        self._episode_seed = np.zeros(worlds, np.int64)
        self._ended = np.ones(worlds, dtype=bool)  # no episode yet: reset() first
        self._alive = np.ones(self.num_envs, dtype=bool)
        self._started = False

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode in every world. ``seed``: world ``w`` runs the episode of seed
        ``seed + w`` (as Gymnasium seeds sub-env i with seed + i); a list gives each world's seed;
        None continues each world's seed stream."""
        if isinstance(seed, list | tuple):
            if len(seed) != self.worlds:
                raise ValueError(f"a list of seeds needs one per world ({self.worlds}), got {len(seed)}")
            seeds = [int(s) for s in seed]
        elif seed is not None:
            super().reset(seed=int(seed))
            seeds = [int(seed) + w for w in range(self.worlds)]
        else:
            seeds = [None] * self.worlds
        starts = {w: self._seeds[w].next(s) for w, s in enumerate(seeds)}
        self._episode_seed[:] = [starts[w] for w in range(self.worlds)]
        step = self._worlds.start(starts)
        self._ended[:] = False
        self._alive[:] = True
        self._started = True
        return step.obs, self._infos(step, np.zeros(self.num_envs, dtype=bool))

    def step(self, actions) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if not self._started:
            raise RuntimeError("call reset() before step()")
        deltas = self._decoder.deltas(actions)
        if deltas.shape != (self.num_envs, 2):
            raise ValueError(f"expected {self.num_envs} actions, got {len(deltas)}")
        resets = {w: self._seeds[w].next() for w in np.flatnonzero(self._ended).tolist()}
        for world, seed in resets.items():
            self._episode_seed[world] = seed
        step = self._worlds.advance(deltas, resets)

        first = (step.status == EnvStatus.FIRST)[self._world_of]
        dead_before = ~self._alive & ~first
        failed = self._alive & ~step.alive & ~first
        terminated = (step.terminated[self._world_of] | ~step.alive) & ~first
        truncated = step.truncated[self._world_of] & step.alive & ~first
        rewards = np.where(dead_before, np.float32(0.0), step.reward)
        self._alive = step.alive.copy()
        self._ended = step.status == EnvStatus.DONE
        return step.obs, rewards, terminated, truncated, self._infos(step, failed)

    def render(self) -> tuple[np.ndarray, ...] | None:
        """One RGB frame (H, W, 3) uint8 per world, with ``render_mode="rgb_array"``."""
        if self.render_mode is None:
            return None
        step, worlds = self._worlds.last, self._worlds
        frames = []
        for w in range(self.worlds):
            rows = worlds.rows(w)
            frames.append(draw_frame(goal=step.goal[w], cylinder=step.cylinder[w],
                                     robot_pose=step.robot_pose[rows], alive=step.alive[rows],
                                     discs=worlds.discs[w], walls=worlds.walls[w],
                                     success_radius_m=self.config.world.success_radius_m))
        return tuple(frames)

    def _infos(self, step, failed: np.ndarray) -> dict[str, Any]:
        """Per slot: its world, the world's tick, episode seed and success; the robot alive,
        and failed at this step. Every slot has every key (the ``_key`` masks are all True)."""
        w = self._world_of
        values = {"world": w.copy(), "tick": step.tick[w], "episode_seed": self._episode_seed[w],
                  "success": step.success[w], "alive": step.alive.copy(), "failed": failed}
        everywhere = np.ones(self.num_envs, dtype=bool)
        return values | {f"_{key}": everywhere for key in INFO_KEYS}
