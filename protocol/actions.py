"""What an algorithm's action means as a change of the two wheel speeds (docs/task.md, Actions).

Every live robot receives (ΔL, ΔR) each tick, in cm/s, which the simulator adds to the current
wheel speeds and clamps to ±10 cm/s. The value-based methods choose one of 9 discrete actions;
the policy-based methods output a point in [-1, 1]² that is scaled to cm/s. The mapping lives in
``protocol`` (pure numpy) because three places must agree on it: the learner, which stores the
algorithm's own action in its replay memory, and the environments of ``tether.envs``, which take
the same actions from other people's algorithms. ``action_shape`` and ``action_dtype`` say what
one stored action looks like.
"""

from __future__ import annotations

from typing import Literal, Protocol

import numpy as np

WHEEL_STEP_CM_S = 0.1
"""docs/task.md, Actions: the discrete step of each wheel, and the paper's continuous range ±0.1 cm/s."""
CONTINUOUS_SCALE_CM_S = {"paper": WHEEL_STEP_CM_S, "original": 1.0}
"""Range of a continuous action per wheel, cm/s: paper ±0.1, the original setup's ±1."""
ActionScale = Literal["paper", "original"]


class ActionSpace(Protocol):
    """Maps a batch of an algorithm's actions to wheel-speed changes."""

    action_shape: tuple[int, ...]
    """Shape of one action as stored in the replay memory."""
    action_dtype: type[np.generic]
    """numpy dtype of a stored action."""

    def to_wheel_deltas(self, actions: np.ndarray) -> np.ndarray:
        """(B, *action_shape) actions -> (B, 2) float32 (ΔL, ΔR), cm/s."""
        ...


class DiscreteWheelActions:
    """9 actions: each wheel slows by a step, keeps its speed, or speeds up by a step.

    a -> ΔL = (a // 3 - 1)·step, ΔR = (a % 3 - 1)·step, so a = 4 keeps both speeds, a = 8 speeds
    both up (forward) and a = 0 slows both down.
    """

    n = 9
    action_shape: tuple[int, ...] = ()
    action_dtype = np.int64

    def __init__(self, step_cm_s: float = WHEEL_STEP_CM_S) -> None:
        self.step_cm_s = step_cm_s
        levels = np.array([-1.0, 0.0, 1.0], dtype=np.float32) * np.float32(step_cm_s)
        grid = np.arange(self.n)
        self._table = np.stack([levels[grid // 3], levels[grid % 3]], axis=1)

    def to_wheel_deltas(self, actions: np.ndarray) -> np.ndarray:
        actions = np.asarray(actions)
        if actions.ndim != 1 or not np.issubdtype(actions.dtype, np.integer):
            raise ValueError(f"expected a (B,) integer array of actions, got {actions.dtype} "
                             f"{actions.shape}")
        if actions.size and (actions.min() < 0 or actions.max() >= self.n):
            raise ValueError(f"discrete actions must be in [0, {self.n - 1}], got "
                             f"{actions.min()} … {actions.max()}")
        return self._table[actions]


class ContinuousWheelActions:
    """A point a ∈ [-1, 1]² (tanh output) -> (ΔL, ΔR) = a·scale; outside values are clipped."""

    action_shape: tuple[int, ...] = (2,)
    action_dtype = np.float32

    def __init__(self, scale_cm_s: float) -> None:
        self.scale_cm_s = scale_cm_s

    def to_wheel_deltas(self, actions: np.ndarray) -> np.ndarray:
        actions = np.asarray(actions)
        if actions.ndim != 2 or actions.shape[1] != 2:
            raise ValueError(f"expected a (B, 2) array of actions, got shape {actions.shape}")
        return (np.clip(actions, -1.0, 1.0) * self.scale_cm_s).astype(np.float32)
