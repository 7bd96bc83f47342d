"""The 31-value observation of every robot, in its own frame (docs/task.md, Observation).

Raw values, as docs/task.md asks: distances in m, angles in rad in (-π, π] (0 straight ahead, positive
counter-clockwise, i.e. to the robot's left), wheel speeds in cm/s. Scaling is the learner's.
"""

from __future__ import annotations

import numpy as np

from protocol.messages import OBS_SIZE
from sim_server.geometry import bearing, length
from sim_server.sensing import SENSOR_COUNT

GOAL_DISTANCE, GOAL_ANGLE = 0, 1
WHEELS = slice(2, 4)
CYLINDER_DISTANCE, CYLINDER_ANGLE = 4, 5
CYLINDER_GOAL_DISTANCE = 6
PROXIMITY = slice(7, 7 + SENSOR_COUNT)
if PROXIMITY.stop != OBS_SIZE:
    raise ImportError(f"observation layout has {PROXIMITY.stop} values, protocol says {OBS_SIZE}")


def observe(robot_pose: np.ndarray, wheels_cm_s: np.ndarray, cylinder_xy: np.ndarray,
            goal_xy: np.ndarray, proximity: np.ndarray) -> np.ndarray:
    """(R, 31) float32 observations.

    robot_pose (R, 3) x, y, heading; wheels_cm_s (R, 2); cylinder_xy and goal_xy (R, 2): the
    cylinder and goal of each robot's environment; proximity (R, 24) readings.
    """
    xy = robot_pose[:, :2]
    vectors = np.empty((3, *xy.shape))  # robot -> goal, robot -> cylinder, cylinder -> goal
    np.subtract(goal_xy, xy, out=vectors[0])
    np.subtract(cylinder_xy, xy, out=vectors[1])
    np.subtract(goal_xy, cylinder_xy, out=vectors[2])
    # the first 7 values are filled as rows (contiguous writes, one by one: a fancy-indexed
    # store costs more than three plain ones), then copied in at once
    head = np.empty((PROXIMITY.start, len(xy)))
    head[GOAL_DISTANCE], head[CYLINDER_DISTANCE], head[CYLINDER_GOAL_DISTANCE] = length(vectors)
    head[GOAL_ANGLE], head[CYLINDER_ANGLE] = bearing(vectors[:2, :, 0], vectors[:2, :, 1],
                                                     robot_pose[:, 2])
    head[WHEELS] = wheels_cm_s.T
    obs = np.empty((len(xy), OBS_SIZE), dtype=np.float32)
    obs[:, : PROXIMITY.start] = head.T
    obs[:, PROXIMITY] = proximity
    return obs
