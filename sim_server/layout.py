"""An episode's layout: a pure function of (EpisodeSpec, WorldSettings) (docs/task.md, The world).

One generator per episode, ``np.random.default_rng(spec.seed)``, drawn in a fixed order:
cylinder start (x, y), goal (x, y), the robots' shared attachment offset, the scenario's
obstacles, then failures (count, who, when). The goal is drawn even when the settings fix it,
so that a fixed goal leaves every later draw, and so the rest of the world, unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from protocol.world import EpisodeSpec, WorldSettings
from sim_server.geometry import wrap_angle
from sim_server.physics import ATTACH_RADIUS_M, MAX_ATTACHED_ROBOTS, ROBOT_RADIUS_M
from sim_server.scenarios import Disc, get_scenario

CYLINDER_START_X_M = (-9.115, -5.885)
"""Cylinder start x ~ U[-9.115, -5.885], m (docs/task.md, The world)."""
CYLINDER_START_Y_M = (-4.115, 4.115)
"""Cylinder start y ~ U[-4.115, 4.115], m (docs/task.md, The world)."""
GOAL_X_M = (3.0, 7.5)
"""Goal x ~ U[3, 7.5], m (docs/task.md, The world)."""
GOAL_Y_M = (-3.0, 3.0)
"""Goal y ~ U[-3, 3], m (docs/task.md, The world)."""
FIXED_GOAL_M = (4.5, 0.0)
"""The goal of the ``goal: fixed`` variant, m, as in the original setup (docs/task.md, The world)."""
FAILURE_TICK_END = 2250
"""A failing robot fails at a tick ~ U{0, ..., 2249} (docs/task.md, Scenarios)."""
START_CLEARANCE_M = 0.05
"""Obstacles keep at least this gap to the start footprint (cylinder plus robots), m."""
NEVER = -1
"""``Layout.fail_tick`` of a robot that does not fail."""


@dataclass(frozen=True, eq=False)
class Layout:
    """Where everything starts, and which robots fail when."""

    spec: EpisodeSpec
    cylinder_xy: np.ndarray
    """(2,) float64 cylinder centre at the start, m."""
    goal_xy: np.ndarray
    """(2,) float64 goal, m."""
    attach_offset_rad: float
    """Angle of robot 0 around the cylinder; robot i sits 2π·i/N further counter-clockwise."""
    discs: np.ndarray
    """(K, 3) float64 static discs x, y, radius, m."""
    boxes: np.ndarray
    """(B, 5) float64 scenario boxes cx, cy, half_w, half_h (m), angle (rad); no border walls."""
    fail_tick: np.ndarray
    """(N,) int64 tick at which each robot fails, or ``NEVER``: a robot with fail tick t fails
    as the episode steps from tick t to t + 1 (its action for that tick is void), and is
    reported dead from tick t + 1 on."""

    def robot_start_poses(self) -> np.ndarray:
        """(N, 3) float64 x, y (m), heading (rad) of each robot: on the attachment circle,
        spaced evenly, facing the cylinder centre."""
        n = self.spec.robots
        around = self.attach_offset_rad + 2.0 * math.pi * np.arange(n) / n
        poses = np.empty((n, 3))
        poses[:, 0] = self.cylinder_xy[0] + ATTACH_RADIUS_M * np.cos(around)
        poses[:, 1] = self.cylinder_xy[1] + ATTACH_RADIUS_M * np.sin(around)
        poses[:, 2] = wrap_angle(around + math.pi)
        return poses


def make_layout(spec: EpisodeSpec, settings: WorldSettings) -> Layout:
    """The layout of episode ``spec``; ValueError if it cannot be built."""
    if spec.robots > MAX_ATTACHED_ROBOTS:
        raise ValueError(f"robots must be at most {MAX_ATTACHED_ROBOTS} to fit around the "
                         f"cylinder, got {spec.robots}")
    scenario = get_scenario(spec.scenario)
    rng = np.random.default_rng(spec.seed)
    cylinder = np.array([rng.uniform(*CYLINDER_START_X_M), rng.uniform(*CYLINDER_START_Y_M)])
    goal = np.array([rng.uniform(*GOAL_X_M), rng.uniform(*GOAL_Y_M)])
    if settings.goal == "fixed":
        goal = np.array(FIXED_GOAL_M)
    offset = rng.uniform(-math.pi, math.pi)
    footprint = Disc(float(cylinder[0]), float(cylinder[1]),
                     ATTACH_RADIUS_M + ROBOT_RADIUS_M + START_CLEARANCE_M)
    placed = scenario.place(spec, rng, footprint)
    fail_tick = draw_failures(rng, spec.robots, spec.failure_max_fraction)
    return Layout(spec=spec, cylinder_xy=cylinder, goal_xy=goal, attach_offset_rad=offset,
                  discs=placed.discs, boxes=placed.boxes, fail_tick=fail_tick)


def draw_failures(rng: np.random.Generator, robots: int, max_fraction: float) -> np.ndarray:
    """k ~ U{0..⌊max_fraction·robots⌋} robots, without replacement, each failing at a tick
    ~ U{0..2249}; (robots,) int64 fail ticks, ``NEVER`` for the others."""
    most = math.floor(max_fraction * robots + 1e-9)  # 0.29 * 100 is 28.999...; it means 29
    count = int(rng.integers(0, most + 1))
    who = rng.choice(robots, size=count, replace=False)
    fail_tick = np.full(robots, NEVER, dtype=np.int64)
    fail_tick[who] = rng.integers(0, FAILURE_TICK_END, size=count)
    return fail_tick
