"""Angle conventions shared by the layout, the observation and the reported poses."""

from __future__ import annotations

import math

import numpy as np


def wrap_angle(angle_rad: np.ndarray | float) -> np.ndarray:
    """Angles mapped into (-π, π], the range of every angle the simulator reports."""
    wrapped = math.pi - np.mod(math.pi - np.asarray(angle_rad, dtype=np.float64), 2.0 * math.pi)
    return np.where(wrapped <= -math.pi, wrapped + 2.0 * math.pi, wrapped)


def length(xy: np.ndarray) -> np.ndarray:
    """Euclidean length of vectors along the last axis (sqrt of the sum of squares: numpy's
    hypot is not vectorised on these machines and was measured 2x slower)."""
    x, y = xy[..., 0], xy[..., 1]
    return np.sqrt(x * x + y * y)


def bearing(dx: np.ndarray, dy: np.ndarray, heading_rad: np.ndarray) -> np.ndarray:
    """Angle of the world vector (dx, dy) seen from a frame facing ``heading_rad``, in (-π, π]:
    0 straight ahead, +π/2 to the left (counter-clockwise)."""
    cos, sin = np.cos(heading_rad), np.sin(heading_rad)
    # atan2 gives -π only for a y of -0.0; adding +0.0 turns -0.0 into +0.0 (IEEE 754)
    return np.arctan2(cos * dy - sin * dx + 0.0, cos * dx + sin * dy)
