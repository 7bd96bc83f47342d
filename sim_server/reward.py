"""Per-robot reward and episode end (docs/task.md, Reward; time limit and success).

R = -2 + cos(angle between CG and the cylinder's displacement over the tick) - mean(p), with CG
the vector cylinder -> goal at the start of the tick and p the robot's 24 readings after it.
The cosine term is shared by the robots of an environment; it is 0 when the cylinder moved less
than ``MIN_DISPLACEMENT_M``. Variant ``proximity_penalty: original``: -0.1·sum(p) instead.
Terminal and time-out bonuses are 0, so the last tick is scored like any other.
"""

from __future__ import annotations

import numpy as np

from protocol.world import WorldSettings
from sim_server.geometry import length

TICK_REWARD = -2.0
"""The constant part of every tick's reward (docs/task.md, Reward)."""
MIN_DISPLACEMENT_M = 1e-4
"""A cylinder that moved less than this over a tick earns no direction term, m (docs/task.md, Reward)."""
ORIGINAL_PENALTY_PER_READING = 0.1
"""``proximity_penalty: original``: each reading costs 0.1 (docs/task.md, Reward)."""


def direction_term(before_xy: np.ndarray, after_xy: np.ndarray, goal_xy: np.ndarray) -> np.ndarray:
    """(E,) cosine between each cylinder's move over the tick and its direction to the goal."""
    move = after_xy - before_xy
    to_goal = goal_xy - before_xy
    moved = length(move)
    lengths = moved * length(to_goal)
    dot = (move * to_goal).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):  # 0/0 where nothing moved
        cosine = dot / lengths
    return np.where((moved >= MIN_DISPLACEMENT_M) & (lengths > 0.0), cosine, 0.0)


def proximity_penalty(proximity: np.ndarray, settings: WorldSettings) -> np.ndarray:
    """(R,) what each robot's (R, 24) readings cost."""
    if settings.proximity_penalty == "original":
        per_reading = ORIGINAL_PENALTY_PER_READING
    else:
        per_reading = 1.0 / proximity.shape[1]  # the mean
    return proximity.sum(axis=1, dtype=np.float64) * per_reading


def tick_reward(direction: np.ndarray, robot_env: np.ndarray, proximity: np.ndarray,
                settings: WorldSettings) -> np.ndarray:
    """(R,) reward of each robot for the tick: its env's ``direction`` term, its own penalty."""
    return TICK_REWARD + direction[robot_env] - proximity_penalty(proximity, settings)


def reached_goal(cylinder_xy: np.ndarray, goal_xy: np.ndarray, settings: WorldSettings) -> np.ndarray:
    """(E,) the cylinder centre is closer to the goal than the success radius."""
    gap = goal_xy - cylinder_xy
    return length(gap) < settings.success_radius_m
