"""The global state of one world, for centralised critics: a fixed-size float32 vector.

Everything comes from the Steps the simulator sends (no extra Box2D reads), in this order:

| values | what | unit |
|---|---|---|
| 0, 1 | goal x, y | m |
| 2, 3, 4 | cylinder x, y, angle | m, rad |
| 5 | episode time: tick / max_ticks | 0 … 1 |
| 6 + 6i … 11 + 6i | robot i: x, y, heading, left and right wheel speed, alive (1/0) | m, rad, cm/s |
| then | the scenario's own (its plug-in's ``state``): see below | m |

cylinders adds each static disc's x, y (radius always 0.5 m); gate the wall's centre x and the
opening's lower and upper edge y (a 10 m gate has no wall: x reads 0, the opening spans -5 … 5 m);
so its size is 6 + 6·robots, plus 2·obstacles for ``cylinders`` and 3 for ``gate`` (``open``
adds nothing).
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from sim_server.physics import ARENA_HALF_LENGTH_M, ARENA_HALF_WIDTH_M, WHEEL_SPEED_MAX_CM_S
from sim_server.scenarios import Statics, get_scenario
from tether.envs.config import WorldConfig

X, Y = ARENA_HALF_LENGTH_M, ARENA_HALF_WIDTH_M
ROBOT_VALUES = 6


def state_size(config: WorldConfig) -> int:
    return len(_bounds(config)[0])


def state_space(config: WorldConfig) -> spaces.Box:
    low, high = _bounds(config)
    return spaces.Box(np.array(low, np.float32), np.array(high, np.float32), dtype=np.float32)


def _bounds(config: WorldConfig) -> tuple[list[float], list[float]]:
    pi, wheel = math.pi, WHEEL_SPEED_MAX_CM_S
    low = [-X, -Y, -X, -Y, -pi, 0.0] + [-X, -Y, -pi, -wheel, -wheel, 0.0] * config.robots
    high = [X, Y, X, Y, pi, 1.0] + [X, Y, pi, wheel, wheel, 1.0] * config.robots
    scenario_low, scenario_high = get_scenario(config.scenario).state_bounds(config.spec(env=0, seed=0))
    return low + scenario_low, high + scenario_high


def world_state(config: WorldConfig, *, goal: np.ndarray, cylinder: np.ndarray, tick: int,
                robot_pose: np.ndarray, wheels: np.ndarray, alive: np.ndarray,
                discs: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """The vector of the table above from one world's slice of a Step (and its statics)."""
    robots = np.concatenate([robot_pose, wheels, alive[:, None]], axis=1)
    scenario = get_scenario(config.scenario).state(Statics(discs, boxes))
    return np.concatenate([goal, cylinder, [tick / config.world.max_ticks], robots.reshape(-1), scenario],
                          dtype=np.float32)
