"""The global state of one world, for centralised critics: a fixed-size float32 vector.

Everything comes from the Steps the simulator sends (no extra Box2D reads), in this order:

| values | what | unit |
|---|---|---|
| 0, 1 | goal x, y | m |
| 2, 3, 4 | cylinder x, y, angle | m, rad |
| 5 | episode time: tick / max_ticks | 0 … 1 |
| 6 + 6i … 11 + 6i | robot i: x, y, heading, left and right wheel speed, alive (1/0) | m, rad, cm/s |
| then, cylinders | each static disc: x, y (radius always 0.5 m) | m |
| then, gate | the wall's centre x, the opening's lower and upper edge y | m |

so its size is 6 + 6·robots, plus 2·obstacles for ``cylinders`` and 3 for ``gate`` (``open``
adds nothing). A gate of 10 m has no wall: its x reads 0 and the opening spans -5 … 5 m.
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from sim_server.physics import ARENA_HALF_LENGTH_M, ARENA_HALF_WIDTH_M, WHEEL_SPEED_MAX_CM_S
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
    if config.scenario == "cylinders":
        low += [-X, -Y] * config.obstacles
        high += [X, Y] * config.obstacles
    elif config.scenario == "gate":
        low += [-X, -Y, -Y]
        high += [X, Y, Y]
    return low, high


def world_state(config: WorldConfig, *, goal: np.ndarray, cylinder: np.ndarray, tick: int,
                robot_pose: np.ndarray, wheels: np.ndarray, alive: np.ndarray,
                discs: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """The vector of the table above from one world's slice of a Step (and its statics)."""
    robots = np.concatenate([robot_pose, wheels, alive[:, None]], axis=1)
    parts = [goal, cylinder, [tick / config.world.max_ticks], robots.reshape(-1)]
    if config.scenario == "cylinders":
        parts.append(discs[:, :2].reshape(-1))
    elif config.scenario == "gate":
        parts.append(_gate(boxes))
    return np.concatenate(parts, dtype=np.float32)


def _gate(boxes: np.ndarray) -> np.ndarray:
    """(wall x, opening low y, opening high y) from the gate's boxes: one below the opening
    (it starts at the arena's lower border), one above it; either may be absent."""
    low, high, x = -Y, Y, 0.0
    for cx, cy, _, half_h, _ in boxes.tolist():
        x = cx
        if math.isclose(cy - half_h, -Y, abs_tol=1e-4):
            low = cy + half_h
        else:
            high = cy - half_h
    return np.array([x, low, high])
