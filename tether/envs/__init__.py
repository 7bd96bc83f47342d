"""The world of ``sim_server`` for other people's algorithms: PettingZoo and Gymnasium APIs.

Thin wrappers over the simulator's own ``VecEnv`` (no socket, no copy of the world code), so an
episode here is the episode a simulator process runs from the same settings, seed and actions:

    env = tether.envs.parallel_env(scenario="open", robots=4)      # PettingZoo ParallelEnv
    envs = tether.envs.vector_env(worlds=8, robots=4)              # Gymnasium VectorEnv

docs/envs.md describes the spaces, ``state()``, failures, the vector layout and autoreset. No
torch here; ``sim_server`` brings Box2D.
"""

from __future__ import annotations

from typing import Any

from protocol.actions import ActionScale
from protocol.world import WorldSettings
from tether.envs.config import WorldConfig, world_config
from tether.envs.parallel import TetherParallelEnv
from tether.envs.vector import TetherVectorEnv


def parallel_env(scenario: str = "open", robots: int = 4, failures: float = 0.0,
                 continuous: bool = False, max_ticks: int = 4500,
                 render_mode: str | None = None, *, world: WorldSettings | None = None,
                 action_scale: ActionScale = "paper", **params: Any) -> TetherParallelEnv:
    """One world, one agent per robot. ``failures``: the largest fraction of robots that may
    fail in an episode; ``continuous``: Box(-1, 1, (2,)) actions instead of Discrete(9);
    ``world``: the other world variants (``max_ticks`` overrides its time limit); ``params``:
    the scenario's (``obstacles=3``, ``gate_opening_m=4.0``, a plug-in's)."""
    config = world_config(scenario, robots, failures, max_ticks, world, **params)
    return TetherParallelEnv(config, continuous=continuous, action_scale=action_scale,
                             render_mode=render_mode)


def vector_env(worlds: int = 8, scenario: str = "open", robots: int = 4, failures: float = 0.0,
               continuous: bool = False, max_ticks: int = 4500,
               render_mode: str | None = None, *, world: WorldSettings | None = None,
               action_scale: ActionScale = "paper", **params: Any) -> TetherVectorEnv:
    """``worlds`` worlds stepped together; one slot per robot (``num_envs = worlds × robots``)."""
    config = world_config(scenario, robots, failures, max_ticks, world, **params)
    return TetherVectorEnv(config, worlds, continuous=continuous, action_scale=action_scale,
                           render_mode=render_mode)


__all__ = ["TetherParallelEnv", "TetherVectorEnv", "WorldConfig", "parallel_env", "vector_env"]
