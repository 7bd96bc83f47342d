"""Bulk access to Box2D bodies on the simulator's hot path: read poses, set velocities.

Every tick reads the pose of every moving body and hands every control body its velocity. Box2D's
Python properties (``body.position.x``) wrap each compiled SWIG call in one or two Python
layers that cost as much as the call itself (measured 1.45 vs 0.73 µs per body read), so these
functions call the SWIG functions under the properties directly, mapped over whole lists, and
pass them SWIG's own pointer objects (``handles``) rather than the Python proxies around them:
a proxy costs each call an attribute look-up (measured 56 vs 94 ns a read).
"""

from __future__ import annotations

from collections.abc import Sequence

import Box2D
import numpy as np


def _compiled(accessor):
    """The compiled SWIG function under a Box2D property's getter or setter."""
    return getattr(accessor, "__func__", accessor)


_POSITION = _compiled(Box2D.b2Body.position.fget)
_ANGLE = _compiled(Box2D.b2Body.angle.fget)
_X = _compiled(Box2D.b2Vec2.x.fget)
_Y = _compiled(Box2D.b2Vec2.y.fget)
_SET_LINEAR_VELOCITY = _compiled(Box2D.b2Body.linearVelocity.fset)
_SET_ANGULAR_VELOCITY = _compiled(Box2D.b2Body.angularVelocity.fset)


def handles(objects: Sequence[object]) -> list[object]:
    """The SWIG pointer objects of these Box2D objects, which the compiled functions take
    as they take the objects. Like the objects, they are valid while their world lives."""
    return [obj.this for obj in objects]


class PoseReader:
    """Reads the poses of a fixed list of bodies, as often as asked.

    ``body.position`` hands out a new proxy object on every call (0.44 µs a body, as much as
    reading x, y and the angle together), but the proxy points at the body's own position
    vector, which Box2D updates in place. So the proxies are taken once, here, and each read
    is three calls per body. They are valid as long as the bodies' world lives: make a new
    reader whenever the bodies change.
    """

    def __init__(self, bodies: Sequence[Box2D.b2Body]) -> None:
        self._bodies = handles(bodies)
        self._positions = handles(list(map(_POSITION, self._bodies)))

    def read(self) -> np.ndarray:
        """(len(bodies), 3) float64 x, y (m) and angle (rad, unwrapped) of each body."""
        count = len(self._bodies)
        poses = np.empty((count, 3))
        poses[:, 0] = np.fromiter(map(_X, self._positions), float, count)
        poses[:, 1] = np.fromiter(map(_Y, self._positions), float, count)
        poses[:, 2] = np.fromiter(map(_ANGLE, self._bodies), float, count)
        return poses


def set_velocities(bodies: Sequence[object], vx_m_s: np.ndarray, vy_m_s: np.ndarray,
                   turn_rad_s: np.ndarray) -> None:
    """Give each body (a Box2D body or its handle) its linear (vx, vy) and angular velocity."""
    list(map(_SET_LINEAR_VELOCITY, bodies, zip(vx_m_s.tolist(), vy_m_s.tolist(), strict=True)))
    list(map(_SET_ANGULAR_VELOCITY, bodies, turn_rad_s.tolist()))
