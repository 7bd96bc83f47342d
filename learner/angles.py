"""One form for every angle a Step carries, whichever convention its simulator writes.

Simulators write headings and bearings signed, in (-π, π] (ours), or unsigned, in [0, 2π)
(clients written before the learner checked angles; ARGoS gives either, depending on the
call): the same direction either way. The networks see angles scaled by π
(learner.observation) and the replay memory keeps the observations as received, so an
unsigned 4.71 would mean something else to them than its signed -1.57. The learner therefore
maps every angle into (-π, π] before anything uses or stores it. Values beyond ±2π are refused
(learner.step_checks, rule ``angles``): no convention writes them, and they are most likely
degrees.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from protocol.messages import Step

PI_F32 = float(np.float32(math.pi))
"""π rounded to float32, a little above π: a float32 (-π, π] is [-PI_F32, PI_F32], since a
float64 angle just above -π rounds to -PI_F32."""
TWO_PI_F32 = float(np.float32(2.0 * math.pi))
"""2π rounded to float32, a little above 2π: the largest angle accepted (an unsigned angle just
below 2π rounds to it)."""
OBS_ANGLES = [1, 5]
"""Observation columns that hold angles: robot → goal, robot → cylinder centre."""


def signed(angles: np.ndarray) -> np.ndarray:
    """float32 angles in [-2π, 2π] mapped into [-PI_F32, PI_F32]; those already there are kept
    bit for bit (the arithmetic is float64, rounded once)."""
    wide = angles.astype(np.float64)
    wide -= 2.0 * math.pi * (wide > PI_F32)
    wide += 2.0 * math.pi * (wide < -PI_F32)
    return wide.astype(np.float32)


def signed_step(step: Step) -> Step:
    """``step`` with obs 1 and 5, the robots' headings and the cylinders' angles in (-π, π]: a
    copy of those three arrays (the decoded ones are read-only views of the frame)."""
    obs, pose, cylinder = step.obs.copy(), step.robot_pose.copy(), step.cylinder.copy()
    obs[:, OBS_ANGLES] = signed(obs[:, OBS_ANGLES])
    pose[:, 2] = signed(pose[:, 2])
    cylinder[:, 2] = signed(cylinder[:, 2])
    return replace(step, obs=obs, robot_pose=pose, cylinder=cylinder)
