"""A picture of one episode's trajectories, from plain arrays (docs/task.md, The experiments: trajectories).

matplotlib is imported when a picture is drawn, with the file-only Agg backend, so neither the
simulator nor a headless machine pays for it otherwise.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sim_server.physics import (
    ARENA_HALF_LENGTH_M,
    ARENA_HALF_WIDTH_M,
    CYLINDER_RADIUS_M,
    ROBOT_RADIUS_M,
)

FIGURE_SIZE_IN = (10.0, 5.6)
DPI = 120
CYLINDER_COLOUR = "tab:red"
OBSTACLE_COLOUR = "0.55"
WALL_COLOUR = "0.25"
GOAL_COLOUR = "tab:green"


def render_trajectory(out: Path | str, *, cylinder: np.ndarray, robots: np.ndarray,
                      goal: np.ndarray, obstacles: np.ndarray, walls: np.ndarray,
                      title: str = "", success_radius_m: float = 2.0) -> None:
    """Write a PNG of one episode to ``out`` (arrays as ``draw_episode`` takes them). The title
    should say how the episode ended (success, ticks)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=FIGURE_SIZE_IN, dpi=DPI)
    draw_episode(ax, cylinder=cylinder, robots=robots, goal=goal, obstacles=obstacles,
                 walls=walls, success_radius_m=success_radius_m)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)


def draw_episode(ax, *, cylinder: np.ndarray, robots: np.ndarray, goal: np.ndarray,
                 obstacles: np.ndarray, walls: np.ndarray, success_radius_m: float = 2.0,
                 legend: bool = True) -> None:
    """Draw one episode onto matplotlib axes ``ax``.

    cylinder (T, 3) and robots (T, N, 3): x, y (m), angle (rad) every tick; goal (2,);
    obstacles (K, 3): discs x, y, radius; walls (W, 5): boxes cx, cy, half_w, half_h, angle.
    """
    import matplotlib
    from matplotlib.patches import Circle, Rectangle

    cylinder, robots = np.asarray(cylinder), np.asarray(robots)
    ax.add_patch(Rectangle((-ARENA_HALF_LENGTH_M, -ARENA_HALF_WIDTH_M), 2 * ARENA_HALF_LENGTH_M,
                           2 * ARENA_HALF_WIDTH_M, fill=False, edgecolor=WALL_COLOUR))
    for cx, cy, half_w, half_h, angle in np.asarray(walls).reshape(-1, 5):
        ax.add_patch(Rectangle((cx - half_w, cy - half_h), 2 * half_w, 2 * half_h,
                               angle=float(np.degrees(angle)), rotation_point="center",
                               color=WALL_COLOUR))
    for x, y, radius in np.asarray(obstacles).reshape(-1, 3):
        ax.add_patch(Circle((x, y), radius, color=OBSTACLE_COLOUR))
    ax.add_patch(Circle(tuple(goal), success_radius_m, fill=False, linestyle="--",
                        edgecolor=GOAL_COLOUR, label=f"success radius {success_radius_m:g} m"))
    ax.plot(*goal, marker="*", markersize=16, color=GOAL_COLOUR, linestyle="none", label="goal")

    colours = matplotlib.colormaps["tab10"]
    for robot in range(robots.shape[1] if robots.ndim == 3 else 0):
        path = robots[:, robot, :2]
        colour = colours(robot % 10)
        ax.plot(path[:, 0], path[:, 1], linewidth=0.8, color=colour, alpha=0.8)
        ax.add_patch(Circle(tuple(path[0]), ROBOT_RADIUS_M, fill=False, edgecolor=colour))
        ax.add_patch(Circle(tuple(path[-1]), ROBOT_RADIUS_M, color=colour))
    if len(cylinder):
        ax.plot(cylinder[:, 0], cylinder[:, 1], linewidth=2.5, color=CYLINDER_COLOUR,
                label="cylinder path")
        ax.add_patch(Circle(tuple(cylinder[0, :2]), CYLINDER_RADIUS_M, fill=False,
                            linestyle=":", edgecolor=CYLINDER_COLOUR, label="start"))
        ax.add_patch(Circle(tuple(cylinder[-1, :2]), CYLINDER_RADIUS_M, alpha=0.35,
                            color=CYLINDER_COLOUR, label="end"))

    margin = 0.3
    ax.set_xlim(-ARENA_HALF_LENGTH_M - margin, ARENA_HALF_LENGTH_M + margin)
    ax.set_ylim(-ARENA_HALF_WIDTH_M - margin, ARENA_HALF_WIDTH_M + margin)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if legend:
        ax.legend(loc="upper left", fontsize=8, framealpha=0.8)
