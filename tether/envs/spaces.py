"""Observation and action spaces of one robot, and the decoding of its actions.

Observation: the simulator's 31 raw values (docs/task.md, Observation; ``sim_server/observe.py``), bounded by
the arena. Actions: the learner's own (``protocol/actions.py``), so a policy trained here acts
the same in ``tether run``: Discrete(9) wheel steps, or a point of Box(-1, 1, (2,)) scaled to
±0.1 cm/s per wheel (``action_scale: original``: ±1 cm/s).
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from protocol.actions import (
    CONTINUOUS_SCALE_CM_S,
    ActionScale,
    ContinuousWheelActions,
    DiscreteWheelActions,
)
from protocol.messages import OBS_SIZE
from sim_server.physics import ARENA_HALF_LENGTH_M, ARENA_HALF_WIDTH_M, WHEEL_SPEED_MAX_CM_S
from sim_server.sensing import SENSOR_COUNT

ARENA_DIAGONAL_M = math.hypot(2 * ARENA_HALF_LENGTH_M, 2 * ARENA_HALF_WIDTH_M)
"""No two points of the arena are further apart than this, m: bounds every distance."""
_HEAD_LOW = [0.0, -math.pi, -WHEEL_SPEED_MAX_CM_S, -WHEEL_SPEED_MAX_CM_S, 0.0, -math.pi, 0.0]
_HEAD_HIGH = [ARENA_DIAGONAL_M, math.pi, WHEEL_SPEED_MAX_CM_S, WHEEL_SPEED_MAX_CM_S,
              ARENA_DIAGONAL_M, math.pi, ARENA_DIAGONAL_M]
OBS_LOW = np.array(_HEAD_LOW + [0.0] * SENSOR_COUNT, dtype=np.float32)
OBS_HIGH = np.array(_HEAD_HIGH + [1.0] * SENSOR_COUNT, dtype=np.float32)
if len(OBS_LOW) != OBS_SIZE:
    raise ImportError(f"observation bounds have {len(OBS_LOW)} values, protocol says {OBS_SIZE}")


def observation_space() -> spaces.Box:
    """One robot's observation: goal distance and bearing, wheels, cylinder distance and
    bearing, cylinder-goal distance, 24 proximity readings (m, rad, cm/s, 0 … 1)."""
    return spaces.Box(OBS_LOW, OBS_HIGH, dtype=np.float32)


class ActionDecoder:
    """One robot's action space and the wheel-speed changes (cm/s) that its actions mean."""

    def __init__(self, continuous: bool, action_scale: ActionScale = "paper") -> None:
        self.continuous = continuous
        self.mapping: ContinuousWheelActions | DiscreteWheelActions = (
            ContinuousWheelActions(CONTINUOUS_SCALE_CM_S[action_scale]) if continuous
            else DiscreteWheelActions())

    def new_space(self) -> spaces.Space:
        """A new action space of one robot (each agent gets its own, to be seeded alone)."""
        if self.continuous:
            return spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        return spaces.Discrete(self.mapping.n)

    def deltas(self, actions) -> np.ndarray:
        """(B,) indices or (B, 2) points -> (B, 2) float32 (ΔL, ΔR), cm/s; ValueError otherwise."""
        return self.mapping.to_wheel_deltas(np.asarray(actions))
