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


class GrownBoxes:
    """Boxes (cx, cy, half_w, half_h, angle) grown by ``grow``, each in its own frame once, so
    that asking which segments cross them is a few array operations."""

    def __init__(self, boxes: np.ndarray, grow: float) -> None:
        cx, cy, hw, hh, angle = (column[None, :] for column in boxes.T.astype(np.float64))
        self.centre, self.half = (cx, cy), (hw + grow, hh + grow)
        self.cos, self.sin = np.cos(angle), np.sin(angle)

    def _local(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(S, W) each point's x and y in each box's frame."""
        dx, dy = points[:, :1] - self.centre[0], points[:, 1:] - self.centre[1]
        return self.cos * dx + self.sin * dy, -self.sin * dx + self.cos * dy

    def crossed(self, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
        """(S,) whether the segment from starts[s] to ends[s] (each (S, 2)) crosses the inside
        of a box; a box the segment starts inside does not block it (a cylinder touching a wall
        is inside its grown box). A segment parallel to a slab divides by zero: the infinities
        say inside it all along or never, as in the simulator's ray test."""
        (x0, y0), (x1, y1) = self._local(starts), self._local(ends)
        enter, leave = np.zeros_like(x0), np.ones_like(x0)
        with np.errstate(divide="ignore", invalid="ignore"):
            for start, end, half in ((x0, x1, self.half[0]), (y0, y1, self.half[1])):
                low, high = (-half - start) / (end - start), (half - start) / (end - start)
                enter = np.maximum(enter, np.minimum(low, high))
                leave = np.minimum(leave, np.maximum(low, high))
        inside = (np.abs(x0) < self.half[0]) & (np.abs(y0) < self.half[1])
        return ((enter < leave) & ~inside).any(axis=1)


class PathDistance:
    """One episode's walls and goal: the shortest distance to the goal from any point."""

    def __init__(self, boxes: np.ndarray, goal: np.ndarray, grow: float) -> None:
        boxes = np.asarray(boxes, np.float64).reshape(-1, 5)
        self.goal = np.asarray(goal, np.float64)
        self.walls = GrownBoxes(boxes, grow - CLEARANCE_M)
        self.corners = _corners(boxes, grow + CLEARANCE_M)
        self.targets = np.vstack([self.goal[None, :], self.corners])
        nodes = np.vstack([self.corners, self.goal[None, :]])
        count = len(nodes)
        i, j = np.triu_indices(count, k=1)
        seen = ~self.walls.crossed(nodes[i], nodes[j])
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
        seen = ~self.walls.crossed(np.broadcast_to(point, self.targets.shape), self.targets)
        if seen[0]:
            return straight
        via = np.hypot(*(self.corners - point).T) + self.corner_to_goal
        best = float(np.min(via[seen[1:]], initial=np.inf))
        return best if np.isfinite(best) else straight
