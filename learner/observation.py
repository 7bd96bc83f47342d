"""Fixed scaling of raw robot observations (docs/task.md, Observation) into the networks' input range.

The simulator sends raw values in metres, radians and cm/s. The networks see each value divided
by a fixed scale, chosen so every input lies in about [-1, 1] (goal distances up to ~2.2):

| index   | value                          | scale  | why                                        |
|---------|--------------------------------|--------|--------------------------------------------|
| 0       | distance robot → goal, m       | 10 m   | half the 20 m arena length                 |
| 1       | angle robot → goal, rad        | π rad  | angles lie in (-π, π]                      |
| 2, 3    | wheel speeds, cm/s             | 10 cm/s| the wheels saturate at ±10 cm/s            |
| 4       | distance robot → cylinder, m   | 1 m    | a gripped robot sits 0.6 m from the centre;|
|         |                                |        | 10 m would squash the change on release    |
| 5       | angle robot → cylinder, rad    | π rad  | as index 1                                 |
| 6       | distance cylinder → goal, m    | 10 m   | as index 0                                 |
| 7 … 30  | proximity readings             | 1      | already in [0, 1]                          |

The scales are constants, not running statistics, so a saved network means the same thing
whenever it is loaded. Changing one changes every saved model's meaning: don't, add a variant.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from protocol.messages import OBS_SIZE

ARENA_DISTANCE_SCALE_M = 10.0
CYLINDER_DISTANCE_SCALE_M = 1.0
ANGLE_SCALE_RAD = math.pi
WHEEL_SPEED_SCALE_CM_S = 10.0

OBS_SCALE = np.array(
    [ARENA_DISTANCE_SCALE_M, ANGLE_SCALE_RAD, WHEEL_SPEED_SCALE_CM_S, WHEEL_SPEED_SCALE_CM_S,
     CYLINDER_DISTANCE_SCALE_M, ANGLE_SCALE_RAD, ARENA_DISTANCE_SCALE_M] + [1.0] * 24,
    dtype=np.float32,
)
"""Divisor of each of the 31 observation values (table above)."""
OBS_INV_SCALE = (1.0 / OBS_SCALE).astype(np.float32)
"""What each value is multiplied by: the networks see ``obs * OBS_INV_SCALE``."""


def scale_observations(obs: np.ndarray) -> np.ndarray:
    """(B, 31) raw observations -> (B, 31) float32 network inputs."""
    obs = np.asarray(obs)
    if obs.ndim != 2 or obs.shape[1] != OBS_SIZE:
        raise ValueError(f"expected observations of shape (B, {OBS_SIZE}), got {obs.shape}")
    return obs.astype(np.float32) * OBS_INV_SCALE


class TorchObservationScaler:
    """The same scaling for tensors already on ``device`` (replay batches in ``update``)."""

    def __init__(self, device: torch.device) -> None:
        self._inv_scale = torch.as_tensor(OBS_INV_SCALE, device=device)

    def __call__(self, obs: torch.Tensor) -> torch.Tensor:
        return obs * self._inv_scale
