"""The cylinder's distance to its goal along the shortest way around the walls.

At a gate, a progress reward measured along the straight line pays nothing for a detour to
the opening, or less than nothing: the detour is sideways or away from the goal. Measured
along the shortest path the cylinder could take, every metre towards the opening is progress.

The walls are the static boxes a FIRST Step lists (the border's and the scenario's), each
grown by the cylinder's radius with square corners (a slight overestimate at the corners).
The shortest path from a point to the goal runs straight, or through corners of the grown
boxes: the corners' distances to the goal are found once an episode (shortest paths over the
graph of corners that see each other), and each tick only which corners the cylinder sees is
asked. Discs (the cylinders scenario) are not walls here: around them progress stays straight.
"""

from __future__ import annotations

import numpy as np

CLEARANCE_M = 0.01
"""How far outside a grown box its corners sit, so a path through a corner is not blocked by
the box it turns around; the blocking test shrinks the boxes by as much."""


def _corners(boxes: np.ndarray, grow: float) -> np.ndarray:
    """(4·W, 2) the corners of each box (cx, cy, half_w, half_h, angle) grown by ``grow``."""
    cx, cy, hw, hh, angle = boxes.T.astype(np.float64)
    signs = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], np.float64)
    local_x = signs[None, :, 0] * (hw + grow)[:, None]
    local_y = signs[None, :, 1] * (hh + grow)[:, None]
    cos, sin = np.cos(angle)[:, None], np.sin(angle)[:, None]
    return np.stack([cx[:, None] + cos * local_x - sin * local_y,
                     cy[:, None] + sin * local_x + cos * local_y], axis=-1).reshape(-1, 2)


def blocked(starts: np.ndarray, ends: np.ndarray, boxes: np.ndarray, grow: float) -> np.ndarray:
    """(S,) whether the segment from starts[s] to ends[s] (each (S, 2)) crosses the inside of
    a box grown by ``grow``; a box the segment starts inside does not block it (the cylinder
    touching a wall is inside its grown box)."""
    if len(boxes) == 0:
        return np.zeros(len(starts), bool)
    cx, cy, hw, hh, angle = (column[None, :] for column in boxes.T.astype(np.float64))
    cos, sin = np.cos(angle), np.sin(angle)

    def local(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        dx, dy = points[:, :1] - cx, points[:, 1:] - cy
        return cos * dx + sin * dy, -sin * dx + cos * dy

    (x0, y0), (x1, y1) = local(starts), local(ends)
    half = (hw + grow, hh + grow)
    enter, leave = np.zeros_like(x0), np.ones_like(x0)
    for start, end, limit in ((x0, x1, half[0]), (y0, y1, half[1])):
        step = end - start
        within = np.abs(start) < limit
        with np.errstate(divide="ignore", invalid="ignore"):
            near, far = (-limit - start) / step, (limit - start) / step
        flat = step == 0.0  # parallel to this slab: inside it all along, or never
        enter = np.maximum(enter, np.where(flat, np.where(within, -np.inf, np.inf),
                                           np.minimum(near, far)))
        leave = np.minimum(leave, np.where(flat, np.inf, np.maximum(near, far)))
    inside = (np.abs(x0) < half[0]) & (np.abs(y0) < half[1])
    return ((enter < leave) & ~inside).any(axis=1)


class PathDistance:
    """One episode's walls and goal: the shortest distance to the goal from any point."""

    def __init__(self, boxes: np.ndarray, goal: np.ndarray, grow: float) -> None:
        self.boxes = np.asarray(boxes, np.float64).reshape(-1, 5)
        self.goal = np.asarray(goal, np.float64)
        self.grow = grow - CLEARANCE_M
        self.corners = _corners(self.boxes, grow + CLEARANCE_M)
        nodes = np.vstack([self.corners, self.goal[None, :]])
        count = len(nodes)
        i, j = np.triu_indices(count, k=1)
        seen = ~blocked(nodes[i], nodes[j], self.boxes, self.grow)
        hops = np.full((count, count), np.inf)
        np.fill_diagonal(hops, 0.0)
        lengths = np.hypot(*(nodes[i] - nodes[j]).T)
        hops[i[seen], j[seen]] = hops[j[seen], i[seen]] = lengths[seen]
        for k in range(count):  # Floyd–Warshall over a few dozen nodes
            hops = np.minimum(hops, hops[:, k:k + 1] + hops[k:k + 1, :])
        self.corner_to_goal = hops[:-1, -1]

    def __call__(self, point: np.ndarray) -> float:
        """The length of the shortest way from ``point`` to the goal; the straight line where
        the walls leave no way at all (a goal inside a grown box)."""
        point = np.asarray(point, np.float64)
        straight = float(np.hypot(*(self.goal - point)))
        targets = np.vstack([self.goal[None, :], self.corners])
        seen = ~blocked(np.broadcast_to(point, targets.shape), targets, self.boxes, self.grow)
        if seen[0]:
            return straight
        via = np.hypot(*(self.corners - point).T) + self.corner_to_goal
        best = float(np.min(via[seen[1:]], initial=np.inf))
        return best if np.isfinite(best) else straight
