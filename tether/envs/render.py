"""An RGB frame of one world, drawn with Pillow (imported when a frame is first drawn).

Top-down, 40 px per m: walls and obstacles grey, the goal and its success circle green, the
cylinder red, live robots blue with a line for their heading, failed robots grey.
"""

from __future__ import annotations

import math

import numpy as np

from sim_server.physics import (
    ARENA_HALF_LENGTH_M,
    ARENA_HALF_WIDTH_M,
    CYLINDER_RADIUS_M,
    ROBOT_RADIUS_M,
)

PX_PER_M = 40
MARGIN_PX = 10
WIDTH_PX = int(2 * ARENA_HALF_LENGTH_M * PX_PER_M) + 2 * MARGIN_PX
HEIGHT_PX = int(2 * ARENA_HALF_WIDTH_M * PX_PER_M) + 2 * MARGIN_PX
BACKGROUND, WALL, GOAL = (250, 250, 245), (90, 90, 90), (40, 160, 60)
CYLINDER, ROBOT, FAILED = (210, 50, 40), (40, 90, 200), (150, 150, 150)


def _px(x: float, y: float) -> tuple[float, float]:
    """Arena metres to image pixels (y up in the arena, down in the image)."""
    return MARGIN_PX + (x + ARENA_HALF_LENGTH_M) * PX_PER_M, MARGIN_PX + (ARENA_HALF_WIDTH_M - y) * PX_PER_M


def draw_frame(*, goal: np.ndarray, cylinder: np.ndarray, robot_pose: np.ndarray,
               alive: np.ndarray, discs: np.ndarray, walls: np.ndarray,
               success_radius_m: float) -> np.ndarray:
    """(HEIGHT_PX, WIDTH_PX, 3) uint8 picture of one world at one tick."""
    from PIL import Image, ImageDraw

    image = Image.new("RGB", (WIDTH_PX, HEIGHT_PX), BACKGROUND)
    draw = ImageDraw.Draw(image)

    def disc(x: float, y: float, radius: float, **style) -> None:
        cx, cy = _px(x, y)
        r = radius * PX_PER_M
        draw.ellipse((cx - r, cy - r, cx + r, cy + r), **style)

    for cx, cy, half_w, half_h, angle in np.asarray(walls, np.float64).reshape(-1, 5).tolist():
        c, s = math.cos(angle), math.sin(angle)
        corners = [(cx + c * dx - s * dy, cy + s * dx + c * dy)
                   for dx, dy in ((-half_w, -half_h), (half_w, -half_h), (half_w, half_h), (-half_w, half_h))]
        draw.polygon([_px(x, y) for x, y in corners], fill=WALL)
    for x, y, radius in np.asarray(discs, np.float64).reshape(-1, 3).tolist():
        disc(x, y, radius, fill=WALL)
    disc(*goal.tolist(), success_radius_m, outline=GOAL, width=2)
    disc(*goal.tolist(), 0.1, fill=GOAL)
    disc(*cylinder[:2].tolist(), CYLINDER_RADIUS_M, fill=CYLINDER)
    for (x, y, heading), live in zip(robot_pose.tolist(), alive.tolist(), strict=True):
        disc(x, y, ROBOT_RADIUS_M, fill=ROBOT if live else FAILED)
        tip = (x + 2 * ROBOT_RADIUS_M * math.cos(heading), y + 2 * ROBOT_RADIUS_M * math.sin(heading))
        draw.line([_px(x, y), _px(*tip)], fill=(0, 0, 0), width=2)
    return np.asarray(image, dtype=np.uint8)
