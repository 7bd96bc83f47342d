"""Policies that need no learning: a random one and a hand-written controller.

A policy maps a batch of raw robot observations (B, 31) to wheel-speed changes (B, 2) in cm/s.
The hand-written controller is the task's scripted heuristic: if the world, the drive or the
wiring is wrong it stops carrying the cylinder home, so it doubles as a physics check.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from protocol.messages import OBS_SIZE
from protocol.world import WHEEL_SPEED_MAX_CM_S

GOAL_ANGLE = 1
WHEEL_LEFT, WHEEL_RIGHT = 2, 3


class Policy(Protocol):
    """Batched observations in, wheel-speed changes out."""

    def wheel_deltas(self, obs: np.ndarray) -> np.ndarray:
        """(B, 31) raw observations -> (B, 2) float32 changes of (left, right) speed, cm/s."""
        ...


class RandomPolicy:
    """Uniform wheel-speed changes within the action range, from a seeded generator."""

    def __init__(self, max_delta_cm_s: float, seed: int) -> None:
        self.max_delta_cm_s = max_delta_cm_s
        self.rng = np.random.default_rng(seed)

    def wheel_deltas(self, obs: np.ndarray) -> np.ndarray:
        shape = (len(obs), 2)
        return self.rng.uniform(-self.max_delta_cm_s, self.max_delta_cm_s, shape).astype(np.float32)


class BaselinePolicy:
    """Turn the base toward the goal, then accelerate toward it.

    Each robot steers on its own observation only (no messages between robots, as in the task):
    the target turn rate is proportional to the goal's bearing, the target forward speed grows
    as the robot faces the goal. The change toward the target is capped at ``max_delta_cm_s``
    per tick, the same bound a learned policy has.
    """

    def __init__(self, max_delta_cm_s: float, turn_gain_cm_s_per_rad: float = 8.0) -> None:
        self.max_delta_cm_s = max_delta_cm_s
        self.turn_gain_cm_s_per_rad = turn_gain_cm_s_per_rad

    def wheel_deltas(self, obs: np.ndarray) -> np.ndarray:
        if obs.ndim != 2 or obs.shape[1] != OBS_SIZE:
            raise ValueError(f"expected observations of shape (B, {OBS_SIZE}), got {obs.shape}")
        bearing = obs[:, GOAL_ANGLE]
        forward = WHEEL_SPEED_MAX_CM_S * np.clip(np.cos(bearing), 0.0, 1.0) ** 4
        turn = np.clip(self.turn_gain_cm_s_per_rad * bearing, -WHEEL_SPEED_MAX_CM_S, WHEEL_SPEED_MAX_CM_S)
        target = np.stack([forward - turn / 2, forward + turn / 2], axis=1)
        target = np.clip(target, -WHEEL_SPEED_MAX_CM_S, WHEEL_SPEED_MAX_CM_S)
        change = target - obs[:, WHEEL_LEFT : WHEEL_RIGHT + 1]
        return np.clip(change, -self.max_delta_cm_s, self.max_delta_cm_s).astype(np.float32)
