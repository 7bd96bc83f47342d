"""One world as a PettingZoo ``ParallelEnv``: every robot an agent, all acting at once.

Agents ``robot_0 … robot_{N-1}``, in the simulator's robot order. Each step every agent in
``agents`` gives an action; the world advances one tick (0.1 s). An agent leaves ``agents``
when its episode ends for it, and never comes back before the next ``reset``:
- its robot failed (lost power, released the cylinder): ``terminations[agent]`` is True at
  the step that first reports it dead;
- the cylinder reached the goal: every agent still in ``agents`` terminates;
- the time limit (``max_ticks``): every agent still in ``agents`` is truncated.
If every robot fails first, ``agents`` is empty and the episode is over for PettingZoo too.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from protocol.actions import ActionScale
from protocol.messages import EnvStatus
from tether.envs.config import WorldConfig
from tether.envs.render import draw_frame
from tether.envs.seeding import EpisodeSeeds
from tether.envs.spaces import ActionDecoder, observation_space
from tether.envs.state import state_space, world_state
from tether.envs.worlds import Worlds

RENDER_MODES = ("rgb_array",)


class TetherParallelEnv(ParallelEnv):
    """See the module docstring; build one with ``tether.envs.parallel_env``."""

    metadata = {"name": "tether_v0", "render_modes": list(RENDER_MODES), "render_fps": 10,
                "is_parallelizable": True}

    def __init__(self, config: WorldConfig, continuous: bool = False,
                 action_scale: ActionScale = "paper", render_mode: str | None = None) -> None:
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode must be one of {RENDER_MODES} or None, got {render_mode!r}")
        self.config = config
        self.render_mode = render_mode
        self.possible_agents = [f"robot_{i}" for i in range(config.robots)]
        self.agents: list[str] = []
        self._index = {agent: i for i, agent in enumerate(self.possible_agents)}
        self._decoder = ActionDecoder(continuous, action_scale)
        self.observation_spaces = {a: observation_space() for a in self.possible_agents}
        self.action_spaces = {a: self._decoder.new_space() for a in self.possible_agents}
        self.state_space = state_space(config)
        self._worlds = Worlds(config, 1)
        self._seeds = EpisodeSeeds()
        self.episode_seed: int | None = None
        """The ``EpisodeSpec.seed`` of the running episode."""

    def observation_space(self, agent: str) -> spaces.Box:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space:
        return self.action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        """Start the episode whose seed is ``seed`` (else the next of the stream it started)."""
        self.episode_seed = self._seeds.next(seed)
        step = self._worlds.start({0: self.episode_seed})
        self.agents = list(self.possible_agents)
        return ({a: step.obs[i].copy() for i, a in enumerate(self.agents)},
                {a: self._info(step) for a in self.agents})

    def step(self, actions: dict[str, Any]):
        """Apply one action per agent in ``agents`` (actions of agents that left are ignored)."""
        if not self.agents:
            raise RuntimeError("the episode is over (no agents left): call reset()")
        unknown = set(actions) - set(self.possible_agents)
        missing = [a for a in self.agents if a not in actions]
        if unknown or missing:
            raise ValueError(f"actions must name every agent in env.agents: missing {missing}, "
                             f"unknown {sorted(unknown)}")
        live = [self._index[a] for a in self.agents]
        deltas = np.zeros((self.config.robots, 2), np.float32)
        deltas[live] = self._decoder.deltas(np.stack([np.asarray(actions[a]) for a in self.agents]))
        step = self._worlds.advance(deltas, {})

        done = step.status[0] == EnvStatus.DONE
        success, truncated = bool(step.terminated[0]), bool(step.truncated[0])
        acting = self.agents
        obs = {a: step.obs[self._index[a]].copy() for a in acting}
        rewards = {a: float(step.reward[self._index[a]]) for a in acting}
        failed = {a: not step.alive[self._index[a]] for a in acting}
        terminations = {a: success or failed[a] for a in acting}
        truncations = {a: truncated and not failed[a] for a in acting}
        infos = {a: self._info(step) for a in acting}
        self.agents = [] if done else [a for a in acting if not failed[a]]
        return obs, rewards, terminations, truncations, infos

    def state(self) -> np.ndarray:
        """The world's global state vector (``tether/envs/state.py`` lists its values)."""
        step, worlds = self._worlds.last, self._worlds
        return world_state(self.config, goal=step.goal[0], cylinder=step.cylinder[0],
                           tick=int(step.tick[0]), robot_pose=step.robot_pose,
                           wheels=step.obs[:, 2:4], alive=step.alive,
                           discs=worlds.discs[0], boxes=worlds.boxes[0])

    def render(self) -> np.ndarray | None:
        """An RGB frame (H, W, 3) uint8 of the world now, with ``render_mode="rgb_array"``."""
        if self.render_mode is None:
            return None
        step, worlds = self._worlds.last, self._worlds
        return draw_frame(goal=step.goal[0], cylinder=step.cylinder[0], robot_pose=step.robot_pose,
                          alive=step.alive, discs=worlds.discs[0], walls=worlds.walls[0],
                          success_radius_m=self.config.world.success_radius_m)

    def close(self) -> None:
        self.agents = []

    @staticmethod
    def _info(step) -> dict[str, Any]:
        return {"tick": int(step.tick[0]), "success": bool(step.success[0])}
